"""What the rApp knows without the wire: its training defaults and the library's scenarios."""
