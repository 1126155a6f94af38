"""Configuration and database plumbing of the Shared Data Layer."""
