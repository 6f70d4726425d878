"""N-dof serial arms with a VSA-II at every joint (paper Sect. VI): description, rigid-body
model, derivation, C generation, compiled library and the arm2-collision scenario."""
