"""The small networks the learners deploy, in numpy: scoring or rendering PPO's actor or the
student needs no torch (their trainers build and train them in torch, and save the weights as
lists in the controller file)."""

from __future__ import annotations

import numpy as np

from cable_mj.errors import CableMJError


class NumpyMLP:
    """A trained tanh MLP with one output, in numpy (float32: the precision torch trained it in,
    and numpy's float32 tanh is vectorised where its float64 one is not). ``weights``:
    ``{"layers": [{"w": (in, out), "b": (out,)}, ...]}``, checked to chain ``inputs`` -> ... -> 1."""

    def __init__(self, weights: dict, inputs: int):
        try:
            self.layers = [
                (np.asarray(layer["w"], dtype=np.float32), np.asarray(layer["b"], dtype=np.float32))
                for layer in weights["layers"]
            ]
        except (KeyError, TypeError, ValueError) as err:
            raise CableMJError(f"malformed network ({err!r})") from None
        if not all(np.all(np.isfinite(w)) and np.all(np.isfinite(b)) for w, b in self.layers):
            raise CableMJError("network holds NaN or infinite weights")
        sizes = [inputs] + [b.shape[0] for _, b in self.layers]
        if sizes[-1] != 1 or any(w.shape != (a, c) for (w, _), a, c in zip(self.layers, sizes[:-1], sizes[1:])):
            raise CableMJError(f"network layers do not chain {inputs} -> ... -> 1: {[w.shape for w, _ in self.layers]}")
        self.inputs = inputs

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """(B, inputs) -> (B,) float64."""
        h = x.astype(np.float32)
        for w, b in self.layers[:-1]:
            h = np.tanh(h @ w + b)
        w, b = self.layers[-1]
        return (h @ w + b)[:, 0].astype(float)
