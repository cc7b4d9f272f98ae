"""Built-in scenarios as YAML data: load them with ``eva_gym.load_scenario(name)``."""
