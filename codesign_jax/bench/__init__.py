"""Benchmarks run by ``codesign bench <target>``; one module per target with ``main(args)``."""
