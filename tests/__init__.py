"""The test suite, by subject; :mod:`tests.helpers` holds what the rule tests share."""
