"""What the tests and the benchmarks share: services, live servers, whole stacks, waiting, fixtures' data.

Not part of the product (no product package imports it, and it is not installed with
``affnas``); it lives beside ``tests/`` rather than inside it so that ``benchmarks/`` can use
it without importing the test suite. See docs/DESIGN.md ("Tests and benchmarks").
"""
