"""mobman.models: the robots' kinematic and dynamic models (pure numpy and Pinocchio)."""
