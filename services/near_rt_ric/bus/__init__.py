"""The xApp on Zenoh: the action queryable and the registry-event subscriber."""
