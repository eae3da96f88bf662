"""services.adapt: the adaptive loop (identified K5...K8 into the base controller)."""
