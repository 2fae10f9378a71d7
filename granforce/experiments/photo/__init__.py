"""Photoelastic boundary forces: the Flamant forward model (model), synthetic images (synth),
the least-squares fit (fit), and image/video reading (images)."""
from granforce.experiments.photo.fit import FitOptions, PhotoFit, fit_frames, fit_image  # noqa: F401
from granforce.experiments.photo.model import PhotoParams, fringe_diameter, intensity, render, retardation, stress  # noqa: F401
from granforce.experiments.photo.synth import SynthSpec, default_contacts, synth_frames, synth_image  # noqa: F401
