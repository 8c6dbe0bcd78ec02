"""Native FMI 2.0 co-simulation FMUs: CasADi-generated C plus a C wrapper, no Python needed.

See ``docs/fmus/native.md``; build with ``python -m fmus.native.build --out build/fmus``.
"""
