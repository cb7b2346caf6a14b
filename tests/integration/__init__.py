"""Tests that train with external MARL libraries (marked ``integration``) and their helpers."""
