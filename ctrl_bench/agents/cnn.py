"""The car-racing Q-network's convolutional body (Appendix A.1), as an SB3 features extractor.

Input (3, 94, 94) uint8, scaled to [0, 1] by SB3; 6 filters 7x7 stride 3, ReLU; 12 filters 4x4
stride 1, ReLU; a dense layer of 216, ReLU. SB3's Q-network adds the linear head (one output
per action) on top when ``net_arch=[]``.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn


class ThesisCNN(BaseFeaturesExtractor):
    """conv(6, 7x7, /3) -> conv(12, 4x4, /1) -> dense(features_dim), all ReLU (A.1)."""

    def __init__(self, observation_space, features_dim: int = 216):
        super().__init__(observation_space, features_dim)
        channels = observation_space.shape[0]
        self.cnn = nn.Sequential(
            nn.Conv2d(channels, 6, kernel_size=7, stride=3),
            nn.ReLU(),
            nn.Conv2d(6, 12, kernel_size=4, stride=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            n_flat = self.cnn(torch.zeros(1, *observation_space.shape)).shape[1]
        self.linear = nn.Sequential(nn.Linear(n_flat, features_dim), nn.ReLU())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.linear(self.cnn(observations))
