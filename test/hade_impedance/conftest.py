import math

import numpy as np
import pytest


def spring_damper_recording(k=3000.0, b=20.0, fs=2000.0, steps=3, noise_n=0.0, air_s=0.3,
                            contact_s=0.4, amplitude_m=0.03, air_delta=0.0, seed=0):
    """Return t, force, delta, delta_dot of a spring-damper foot: air, contact, ..., air."""
    rng = np.random.default_rng(seed)
    t, f, d, v = [], [], [], []
    dt = 1.0 / fs
    now = 0.0
    for _ in range(steps):
        for _ in range(int(air_s * fs)):
            t.append(now)
            f.append(0.0)
            d.append(air_delta)
            v.append(0.0)
            now += dt
        n = int(contact_s * fs)
        for i in range(n):
            tau = i * dt
            w = math.pi / contact_s
            di = amplitude_m * math.sin(w * tau) + 0.1 * amplitude_m * math.sin(7 * w * tau)
            vi = amplitude_m * w * math.cos(w * tau) + 0.7 * amplitude_m * w * math.cos(
                7 * w * tau)
            t.append(now)
            f.append(max(k * di + b * vi, 0.0))
            d.append(di)
            v.append(vi)
            now += dt
    for _ in range(int(air_s * fs)):
        t.append(now)
        f.append(0.0)
        d.append(air_delta)
        v.append(0.0)
        now += dt
    f = np.array(f) + noise_n * rng.normal(size=len(f))
    return np.array(t), f, np.array(d), np.array(v)


@pytest.fixture()
def recording():
    return spring_damper_recording
