"""``rgw``: run the gateway and talk to it from the shell."""
