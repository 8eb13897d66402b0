"""Synthesis: sliders or latents -> decoded clip -> global joint positions, long walks, BVH export.

``decode``    :class:`Synthesizer` (model + normaliser + PCA sliders) and its loaders.
``body``      the body-local frame of a pose (root on the ground, heading) and rigid ground transforms.
``sequence``  append clips into one long motion (continue root and heading, blend, match the leading leg).
``export``    recover joint rotations from positions and write BVH on the common skeleton.
"""
