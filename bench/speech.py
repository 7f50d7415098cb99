#!/usr/bin/env python3
"""Speech accuracy and time: synthesised commands, transcribed and parsed, against their peer.

Commands are drawn (seeded) from ten phrasings over a home's vocabulary —
every graspable class and its common synonyms, three people (alice, bob,
astronaut), two named bins (banana bin = tag 2, toy box = tag 3) and numbered
tags — each with the :class:`~fetchd.mission.command.Command` it must parse
to. Each command is spoken by one flite voice and one espeak-ng voice (round
robin over flite slt/rms/awb/kal and espeak-ng en-us, en-us+f3, en+m3), and
every third flite utterance is heard again in a room (numpy: a 0.25 s
exponential-decay reverb at -5 dB and pink noise at 20 dB SNR throughout,
``--snr``; at 15 dB pink noise pocketsphinx gets about half right).
Every utterance is padded with quiet noise (-60 dBFS) to the 5 s a `listen`
records, so the time per utterance is the time per 5 s recording.

Exact parse: ``RuleParser.parse(transcript) == expected`` (object, destination
kind and name/id all right). Figures per voice group: exact-parse rate,
median and p90 seconds of transcription per 5 s utterance, wall clock and CPU
(the process's own time, which other processes on a shared machine do not
inflate).

Backends: fetchd's pocketsphinx with the generated grammar (the one offline
backend). The peer, in the same run, is pocketsphinx with its general en-us
language model and no grammar, followed by the same parser, on the flite
utterances (``--peer N`` of them; 0 to skip). Online backends (Google) are not
benchmarked: no network here.

Goals (issue 14): ≥ 95 % exact with flite voices, < 0.5 s per 5 s utterance.

    .venv/bin/python bench/speech.py [--commands 64] [--seed 0] [--peer 24] [--snr 20] [--all-voices] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from fetchd.mission.command import Command, Destination, ParseError  # noqa: E402
from fetchd.mission.parser import RuleParser  # noqa: E402
from fetchd.mission.vocabulary import GRASPABLE_COCO, TagBin, Vocabulary, spell_number  # noqa: E402
from fetchd.speech.audio import RATE, Audio, read_wav  # noqa: E402
from fetchd.speech.sphinx import SphinxBackend  # noqa: E402

FLITE = ("slt", "rms", "awb", "kal")
ESPEAK = ("en-us", "en-us+f3", "en+m3")
PEOPLE = ("alice", "bob", "astronaut")
BINS = (TagBin(2, "banana bin"), TagBin(3, "toy box"))
#: what people call some classes, so synonyms are heard too
SAID = {"cup": ("cup", "mug"), "sports ball": ("ball", "sports ball"), "cell phone": ("phone", "cell phone"),
        "teddy bear": ("teddy bear", "teddy"), "remote": ("remote", "remote control")}
PAD_SECONDS = 5.0


def vocabulary() -> Vocabulary:
    return Vocabulary(objects=GRASPABLE_COCO, people=PEOPLE, bins=BINS)


def commands(n: int, seed: int) -> list[tuple[str, Command]]:
    """``n`` (text, expected command) pairs over ten phrasings, every class at least once."""
    rng = random.Random(seed)
    objs = list(GRASPABLE_COCO)
    out = []
    for i in range(n):
        cls = objs[i % len(objs)] if i < len(objs) else rng.choice(objs)
        said = rng.choice(SAID.get(cls, (cls,)))
        who = rng.choice(PEOPLE)
        b = rng.choice(BINS)
        tag = rng.choice((1, 4, 5, 7, 9, 12))
        kind = i % 10
        home, person, binned = Destination.home(), Destination.person(who), Destination.tag(b.id, b.name)
        tagged = Destination.tag(tag)
        text, dest = [
            (f"bring me the {said}", home),
            (f"take the {said} to {who}", person),
            (f"put the {said} in the {b.name}", binned),
            (f"give {who} the {said}", person),
            (f"drop the {said} on tag {spell_number(tag)}", tagged),
            (f"could you grab me the {said} please", home),
            (f"carry the {said} to marker {spell_number(tag)}", tagged),
            (f"fetch the {said}", home),
            (f"hand the {said} to {who}", person),
            (f"bring the {said} back here", home),
        ][kind]
        out.append((text, Command.fetch(cls, dest)))
    return out


def synthesise(text: str, voice: str, path: str) -> None:
    engine, name = voice.split(":", 1)
    if engine == "flite":
        cmd = ["flite", "-voice", name, "-t", text, "-o", path]
    else:
        cmd = ["espeak-ng", "-v", name, "-w", path, text]
    subprocess.run(cmd, check=True, capture_output=True, timeout=30)


def room(audio: Audio, rng: np.random.Generator, snr_db: float = 20.0) -> Audio:
    """The utterance in a room: a 0.25 s exponential reverb tail and pink noise at ``snr_db``."""
    x = audio.samples.astype(np.float64)
    n = int(0.25 * RATE)
    ir = rng.standard_normal(n) * np.exp(-np.arange(n) / (0.05 * RATE))
    ir *= np.sqrt(0.3 / np.sum(ir ** 2))      # the tail carries 0.3 of the direct sound's energy (-5 dB)
    ir[0] = 1.0
    wet = np.convolve(x, ir)[:len(x)]
    wet *= np.max(np.abs(x)) / max(np.max(np.abs(wet)), 1.0)
    white = rng.standard_normal(len(x))
    spectrum = np.fft.rfft(white) / np.sqrt(np.arange(1, len(white) // 2 + 2))
    pink = np.fft.irfft(spectrum, len(x))
    p_sig = np.mean(wet[np.abs(wet) > 0.05 * np.max(np.abs(wet))] ** 2)   # the speech, not the pauses
    pink *= np.sqrt(p_sig / 10 ** (snr_db / 10) / np.mean(pink ** 2))
    return Audio(np.clip(wet + pink, -32768, 32767).astype(np.int16))


def pad(audio: Audio, rng: np.random.Generator, seconds: float = PAD_SECONDS) -> Audio:
    """The utterance 0.5 s into a ``seconds`` recording of a quiet room (-60 dBFS noise)."""
    total = max(int(seconds * RATE), len(audio.samples) + RATE // 2)
    out = rng.standard_normal(total) * 32768 * 10 ** (-60 / 20)
    start = RATE // 2
    out[start:start + len(audio.samples)] += audio.samples
    return Audio(np.clip(out, -32768, 32767).astype(np.int16))


@dataclass
class Utterance:
    text: str
    expected: Command
    voice: str
    noisy: bool
    audio: Audio

    @property
    def group(self) -> str:
        return self.voice.split(":")[0] + (" + room noise" if self.noisy else "")


def utterances(cmds, seed: int, all_voices: bool, tmp: str, snr_db: float = 20.0) -> list[Utterance]:
    rng = np.random.default_rng(seed)
    have_flite, have_espeak = shutil.which("flite"), shutil.which("espeak-ng")
    out = []
    for i, (text, expected) in enumerate(cmds):
        voices = []
        if have_flite:
            voices += [f"flite:{v}" for v in FLITE] if all_voices else [f"flite:{FLITE[i % len(FLITE)]}"]
        if have_espeak:
            voices += [f"espeak:{v}" for v in ESPEAK] if all_voices else [f"espeak:{ESPEAK[i % len(ESPEAK)]}"]
        for v in voices:
            path = os.path.join(tmp, f"u{i}_{v.replace(':', '_').replace('+', '_')}.wav")
            synthesise(text, v, path)
            clean = read_wav(path)
            padded = pad(clean, rng)
            out.append(Utterance(text, expected, v, False, padded))
            if v.startswith("flite") and i % 3 == 0:
                out.append(Utterance(text, expected, v, True, room(padded, rng, snr_db)))
    return out


def run_backend(name: str, transcribe, parser: RuleParser, utts: list[Utterance]) -> list[dict]:
    rows = []
    for u in utts:
        t0, c0 = time.perf_counter(), time.process_time()
        heard = transcribe(u.audio)
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
        try:
            got = parser.parse(heard)
            ok, why = got == u.expected, got.describe()
        except ParseError as exc:
            ok, why = False, exc.code.value
        rows.append({"backend": name, "voice": u.voice, "group": u.group, "said": u.text, "heard": heard,
                     "ok": ok, "parsed": why, "seconds": seconds, "cpu": cpu,
                     "audio_seconds": u.audio.seconds})
    return rows


def general_lm_transcriber():
    """The peer: pocketsphinx's general en-us language model, no grammar."""
    from pocketsphinx import Decoder
    d = Decoder(loglevel="FATAL")

    def transcribe(audio: Audio) -> str:
        d.start_utt()
        d.process_raw(audio.raw(), full_utt=True)
        d.end_utt()
        h = d.hyp()
        return h.hypstr if h is not None else ""
    return transcribe


def summarise(rows: list[dict]) -> list[dict]:
    table = []
    keys = sorted({(r["backend"], r["group"]) for r in rows})
    for backend, group in keys:
        sel = [r for r in rows if r["backend"] == backend and r["group"] == group]
        per5 = sorted(r["seconds"] * PAD_SECONDS / r["audio_seconds"] for r in sel)
        cpu5 = sorted(r["cpu"] * PAD_SECONDS / r["audio_seconds"] for r in sel)
        table.append({"backend": backend, "group": group, "n": len(sel),
                      "exact": sum(r["ok"] for r in sel), "rate": sum(r["ok"] for r in sel) / len(sel),
                      "p50_s": statistics.median(per5), "p90_s": per5[min(len(per5) - 1, int(0.9 * len(per5)))],
                      "cpu_p50_s": statistics.median(cpu5), "cpu_p90_s": cpu5[min(len(cpu5) - 1, int(0.9 * len(cpu5)))],
                      "voices": sorted({r["voice"] for r in sel})})
    return table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--commands", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--peer", type=int, default=24, help="flite utterances the general-LM peer decodes (0: none)")
    ap.add_argument("--all-voices", action="store_true", help="every command in every voice (slow)")
    ap.add_argument("--snr", type=float, default=20.0, help="room noise: speech-to-noise ratio, dB")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--show-errors", action="store_true")
    args = ap.parse_args(argv)
    if not (shutil.which("flite") or shutil.which("espeak-ng")):
        print("neither flite nor espeak-ng is installed: nothing to synthesise", file=sys.stderr)
        return 2
    vocab = vocabulary()
    parser = RuleParser(vocab)
    cmds = commands(args.commands, args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        utts = utterances(cmds, args.seed, args.all_voices, tmp, args.snr)
    t0 = time.perf_counter()
    sphinx = SphinxBackend(vocab)
    load = time.perf_counter() - t0
    rows = run_backend("pocketsphinx+grammar", lambda a: sphinx.transcribe(a).text, parser, utts)
    peer_load = None
    if args.peer:
        t0 = time.perf_counter()
        peer = general_lm_transcriber()
        peer_load = time.perf_counter() - t0
        flite = [u for u in utts if u.voice.startswith("flite") and not u.noisy][:args.peer]
        rows += run_backend("peer: pocketsphinx general LM", peer, parser, flite)
    table = summarise(rows)
    if args.json:
        print(json.dumps({"commands": len(cmds), "utterances": len(utts), "load_s": load,
                          "peer_load_s": peer_load, "table": table, "rows": rows}, indent=1))
        return 0
    print(f"{len(cmds)} commands, {len(utts)} utterances padded to {PAD_SECONDS:.0f} s; "
          f"grammar decoder load {load:.2f} s" + (f", peer LM load {peer_load:.2f} s" if peer_load else ""))
    print("seconds per 5 s utterance: wall clock (what a person waits) and CPU (what the code costs; on a "
          "shared machine the wall clock includes other processes' turns)")
    print(f"{'backend':32s} {'voices':20s} {'n':>4s} {'exact':>6s} {'rate':>7s} {'wall p50':>9s} {'wall p90':>9s} "
          f"{'cpu p50':>8s} {'cpu p90':>8s}")
    for t in table:
        print(f"{t['backend']:32s} {t['group']:20s} {t['n']:4d} {t['exact']:6d} {100 * t['rate']:6.1f}% "
              f"{t['p50_s']:9.3f} {t['p90_s']:9.3f} {t['cpu_p50_s']:8.3f} {t['cpu_p90_s']:8.3f}")
    try:
        print(f"load average while running: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    except OSError:
        pass
    per_voice: dict[tuple[str, str], list[bool]] = {}
    for r in rows:
        per_voice.setdefault((r["backend"], r["voice"]), []).append(r["ok"])
    print("per voice: " + ", ".join(f"{v} {sum(ok)}/{len(ok)}" for (b, v), ok in sorted(per_voice.items())
                                    if b.startswith("pocketsphinx")))
    if args.show_errors:
        for r in rows:
            if not r["ok"]:
                print(f"  {r['backend'][:12]:12s} {r['voice']:16s} said {r['said']!r} heard {r['heard']!r} "
                      f"-> {r['parsed']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
