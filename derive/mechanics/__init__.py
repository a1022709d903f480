"""Euler-Lagrange mechanics of one system: its specification (a system module's fields), M, C
and G from the Lagrangian, an agent's copy in its own symbols, structural properties, and the
form of the adaptation gain Lambda a system declares.
"""
