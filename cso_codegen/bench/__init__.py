"""Benchmarks: speed and size, measured in one run, printed as a table and written as JSON.

``python -m cso_codegen bench`` (suite) runs the sections; each module also runs alone
(``python -m cso_codegen.bench.NAME``). Nothing here is asserted by the tests.
"""
