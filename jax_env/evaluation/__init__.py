"""What a policy or a demonstration does: the thesis-style evaluation and push tests (`evaluate`),
rendering, the parity cases of the Rust runtime, throughput benches and the kick-parameter tuning."""
