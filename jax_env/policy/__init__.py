"""The policy: its networks (a brax network factory: the policy and value MLPs, the action distribution)
its file (`export`: policy.safetensors written and read, docs/contracts.md "Policy file") and its
training checkpoints (`checkpoints`: normaliser, policy and value parameters). Training builds, saves
and exports it; the evaluation loads and runs it."""
