"""services.ident: the identification service (K5…K8 of the Twil, the WAM's payload)."""
