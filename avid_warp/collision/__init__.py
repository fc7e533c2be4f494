"""Collisions: screening of dense-output paths (broad phase), the shape narrow phase and the
contact response, overlap checks, and the propagation step that ties them together."""
