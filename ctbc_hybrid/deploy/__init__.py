"""The deploy runner: an exported policy run in plain MuJoCo from its files alone."""
