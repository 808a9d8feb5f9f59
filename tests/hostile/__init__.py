"""The hostile-input tier: seeded maps and starts at the places where exactness matters.

``generate`` builds scenarios (as documents of the scenario format) and start
configurations from a seed, without importing vfexact; ``check`` runs the
verifier on one map and checks every verdict against the reference
simulator.  ``docs/hostile-tier.md`` describes both.
"""
