"""`tpfc control`: the policy as the vehicle's companion, and its MAVLink client of the vehicle."""
