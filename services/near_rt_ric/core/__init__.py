"""The xApp's configuration."""
