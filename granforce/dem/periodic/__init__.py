"""The vibration scene: harmonic contacts, periodic in x, a fixed top (scene), its kernels (kernels) and its static solve (static)."""
