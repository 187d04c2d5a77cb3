"""Sound synthesis: notes to samples (numpy); :func:`sgim.report.episodes.write_wav` writes them to a WAV.

A note is ``(frequency f in Hz, amplitude A in (0, 1])``.  Each lasts
``note_duration`` seconds and the notes play one after the other.  A note is a
harmonic tone under an envelope:

    s(t) = A * env(t) * sum_k w_k sin(2 pi k f t) / sum_k w_k       (k = 1 .. len(weights))
    env(t) = min(1, t / attack) * exp(-t / decay) * min(1, (T - t) / attack)

with ``attack`` = 5 ms, ``decay`` = T / 3 and T the note duration, so |s| <= A,
the fundamental f dominates the spectrum and no note clicks at its ends.
Harmonics at or above the Nyquist frequency are left out.

Pitches and intensities of the sound model are musical units:
``midi_to_hz(m) = 440 * 2 ** ((m - 69) / 12)`` (MIDI note number, A4 = 69)
and ``db_to_amplitude(I) = 10 ** (I / 20)`` (dB relative to full scale).
"""

from __future__ import annotations

import numpy as np

HARMONICS = (1.0, 0.5, 0.25, 0.125)
ATTACK = 0.005


def midi_to_hz(m) -> np.ndarray:
    """Frequency of MIDI note number(s) ``m``: 440 * 2^((m - 69) / 12) Hz."""
    return 440.0 * np.power(2.0, (np.asarray(m, dtype=float) - 69.0) / 12.0)


def db_to_amplitude(level) -> np.ndarray:
    """Amplitude of a level in dB full scale: 10^(I / 20) (0 dB -> 1)."""
    return np.power(10.0, np.asarray(level, dtype=float) / 20.0)


def note_name(m: float) -> str:
    """The nearest equal-tempered note name of MIDI number ``m`` (60 -> 'C4')."""
    k = int(round(float(m)))
    return ["C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B"][k % 12] + str(k // 12 - 1)


def synthesise(notes, sample_rate: int = 22050, note_duration: float = 0.5,
               weights=HARMONICS) -> np.ndarray:
    """Samples in [-1, 1] of ``notes`` ((n, 2): frequency Hz, amplitude) played in order (module docstring).

    Returns ``n * round(note_duration * sample_rate)`` float samples.
    """
    notes = np.asarray(notes, dtype=float)
    if notes.ndim != 2 or notes.shape[1] != 2 or len(notes) == 0:
        raise ValueError(f"notes must be an (n, 2) array of (frequency, amplitude) with n >= 1, got shape {notes.shape}")
    if isinstance(sample_rate, bool) or int(sample_rate) != sample_rate or sample_rate < 1000:
        raise ValueError(f"sample_rate must be an integer >= 1000, got {sample_rate!r}")
    if not (np.isfinite(note_duration) and note_duration > 2 * ATTACK):
        raise ValueError(f"note_duration must be > {2 * ATTACK} s, got {note_duration!r}")
    freq, amp = notes[:, 0], notes[:, 1]
    nyquist = sample_rate / 2
    if not np.all(np.isfinite(freq) & (freq > 0) & (freq < nyquist)):
        raise ValueError(f"note frequencies must be in (0, {nyquist:g}) Hz for sample_rate {sample_rate}, got {freq}")
    if not np.all(np.isfinite(amp) & (amp >= 0) & (amp <= 1)):
        raise ValueError(f"note amplitudes must be in [0, 1], got {amp}")
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or w.size == 0 or not np.all(w >= 0) or w[0] <= 0:
        raise ValueError(f"weights must be non-negative harmonic weights with w_1 > 0, got {weights!r}")
    n = int(round(note_duration * sample_rate))
    t = np.arange(n) / sample_rate
    T = n / sample_rate
    envelope = np.minimum(1.0, t / ATTACK) * np.exp(-t / (T / 3)) * np.minimum(1.0, (T - t) / ATTACK)
    k = np.arange(1, w.size + 1)
    # (notes, harmonics, samples); harmonics at or above Nyquist get no weight
    wk = np.where(k[None, :] * freq[:, None] < nyquist, w[None, :], 0.0)
    tone = np.einsum("nk,nks->ns", wk, np.sin(2 * np.pi * (k[None, :, None] * freq[:, None, None]) * t))
    tone *= (amp / wk.sum(axis=1))[:, None] * envelope
    return tone.reshape(-1)
