"""State encoders learned from images: the small VAE of chapter 3 (``vae``), the ResNet-style VAE of the
chapter 5 camera task (``image_vae``), and the loss terms they share (``losses``)."""

from skillweave.representation.image_vae import FitCache, FitRecord, ImageVAE, ImageVAEConfig
from skillweave.representation.losses import gaussian_kl, reparameterize, ssim, structural_loss
from skillweave.representation.vae import VAE, VAEConfig, VAEStateEncoder

__all__ = [
    "VAE",
    "FitCache",
    "FitRecord",
    "ImageVAE",
    "ImageVAEConfig",
    "VAEConfig",
    "VAEStateEncoder",
    "gaussian_kl",
    "reparameterize",
    "ssim",
    "structural_loss",
]
