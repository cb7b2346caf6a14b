"""The environment: rules, collisions, the AEC and vector envs, scenarios and their errors,
observations, rendering, play, record and the command lines."""
