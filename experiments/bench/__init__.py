"""Benchmarks behind ``ckik bench``: loop latency, batched throughput, QP backends."""
