"""Live sessions: a running loop tuned from MeshCat's sliders and buttons
(`controls`), run at real time (`session`)."""
