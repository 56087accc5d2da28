"""Safe expressions: the parser, the guarded numba JIT cache, and step-reach helpers."""
