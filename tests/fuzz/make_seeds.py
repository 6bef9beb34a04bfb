#!/usr/bin/env python3
"""Writes the hand-made seed inputs of tests/fuzz/corpus/<target>/seed-* (valid inputs and a few
near misses). The rest of each corpus is what fuzzing found, minimized with -merge=1.
Run again only to change the seeds: python3 tests/fuzz/make_seeds.py"""
import json
import math
import os
import struct

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")


def put(target, name, data):
    d = os.path.join(ROOT, target)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, "seed-" + name), "wb") as f:
        f.write(data)


# --- WAV ------------------------------------------------------------------------------------
def chunk(tag, body):
    return tag + struct.pack("<I", len(body)) + body + (b"\0" if len(body) % 2 else b"")


def wav(fmt_tag, channels, rate, bits, frames, extra_chunks=b"", extensible=False):
    block = channels * bits // 8
    fmt = struct.pack("<HHIIHH", 0xFFFE if extensible else fmt_tag, channels, rate, rate * block, block, bits)
    if extensible:
        guid_tail = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"
        fmt += struct.pack("<HHI", 22, bits, 0) + struct.pack("<H", fmt_tag) + guid_tail
    data = b""
    for i in range(frames):
        for c in range(channels):
            x = math.sin(0.3 * i + c)
            if fmt_tag == 3:
                data += struct.pack("<f" if bits == 32 else "<d", x)
            elif bits == 8:
                data += struct.pack("<B", int(128 + 127 * x))
            elif bits == 16:
                data += struct.pack("<h", int(32767 * x))
            elif bits == 24:
                data += struct.pack("<i", int(8388607 * x))[:3]
            else:
                data += struct.pack("<i", int(2147483647 * x))
    body = b"WAVE" + chunk(b"fmt ", fmt) + extra_chunks + chunk(b"data", data)
    return b"RIFF" + struct.pack("<I", len(body)) + body


put("wav", "pcm16-mono", wav(1, 1, 22050, 16, 16))
put("wav", "pcm8-stereo", wav(1, 2, 8000, 8, 8))
put("wav", "pcm24-mono", wav(1, 1, 44100, 24, 8))
put("wav", "pcm32-3ch", wav(1, 3, 48000, 32, 4))
put("wav", "float32-stereo", wav(3, 2, 22050, 32, 6))
put("wav", "float64-mono", wav(3, 1, 96000, 64, 4))
put("wav", "extensible-pcm16", wav(1, 2, 44100, 16, 4, extensible=True))
put("wav", "list-chunk-odd", wav(1, 1, 22050, 16, 4, extra_chunks=chunk(b"LIST", b"INFOabc")))
put("wav", "truncated-data", wav(1, 1, 22050, 16, 16)[:-7])
put("wav", "empty-data", wav(1, 1, 22050, 16, 0))

# --- Layouts --------------------------------------------------------------------------------
put("layout", "builtin", '"unimodal"')
put("layout", "builtin-multi", '"multimodal"')
put("layout", "grid", json.dumps({"name": "g", "columns": ["C", "D", "E#", "Bb"], "durations": [0.5, 1],
                                   "column_width_m": 0.04, "row_height_m": 0.04}))
put("layout", "keys", json.dumps({"name": "two", "width_m": 0.3, "height_m": 0.15, "keys": [
    {"note": "C", "duration_s": 0.5, "x0_m": 0.0, "y0_m": 0.0, "x1_m": 0.1, "y1_m": 0.05, "column": 0, "row": 0},
    {"note": "G#", "duration_s": 1.0, "x0_m": 0.1, "y0_m": 0.0, "x1_m": 0.2, "y1_m": 0.05}]}))
put("layout", "tiny-key", json.dumps({"name": "tiny", "width_m": 0.3, "height_m": 0.15, "keys": [
    {"note": "C", "duration_s": 0.5, "x0_m": 0.1, "y0_m": 0.05, "x1_m": 0.100001, "y1_m": 0.050001,
     "column": 0, "row": 0}]}))
put("layout", "overlap", json.dumps({"width_m": 0.3, "height_m": 0.15, "keys": [
    {"note": "C", "duration_s": 0.5, "x0_m": 0.0, "y0_m": 0.0, "x1_m": 0.1, "y1_m": 0.1},
    {"note": "D", "duration_s": 0.5, "x0_m": 0.05, "y0_m": 0.05, "x1_m": 0.15, "y1_m": 0.15}]}))

# --- Models ---------------------------------------------------------------------------------
igmm = {"format": "notereach.igmm", "version": 1, "dim": 2, "num_samples": 3,
        "options": {"initial_scale": [1.0, 2.0], "novelty_quantile": 0.95, "min_posterior": 1e-10,
                    "prune_min_age": 100, "prune_min_support": 1.5, "refactor_every": 64,
                    "min_scale": [0.001, 0.002]},
        "fingerprint": 0,
        "components": [
            {"weight": 0.5, "support": 1.5, "created_at": 0, "updates_since_refactor": 1, "mean": [0.0, 0.0],
             "covariance": [[1.0, 0.0], [0.0, 4.0]], "precision": [[1.0, 0.0], [0.0, 0.25]],
             "log_det_covariance": math.log(4.0)},
            {"weight": 0.5, "support": 1.5, "created_at": 2, "updates_since_refactor": 0, "mean": [5.0, -1.0],
             "covariance": [[2.0, 0.5], [0.5, 1.0]], "precision": [[4 / 7, -2 / 7], [-2 / 7, 8 / 7]],
             "log_det_covariance": math.log(1.75)}]}
put("model", "igmm-2d", json.dumps(igmm))
empty = dict(igmm, components=[], num_samples=0)
put("model", "igmm-empty", json.dumps(empty))
gmm = {"format": "notereach.gmm", "version": 1, "dim": 3, "dims": [0, 1, 2], "components": [
    {"weight": 2, "mean": [0, 1, 2], "covariance": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]},
    {"weight": 1, "mean": [1, 1, 1], "covariance": [[2, 0.1, 0], [0.1, 1, 0], [0, 0, 0.5]]}]}
put("model", "gmm-3d", json.dumps(gmm))
put("model", "gmm-not-pd", json.dumps(dict(gmm, components=[
    {"weight": 1, "mean": [0, 0, 0], "covariance": [[1, 2, 0], [2, 1, 0], [0, 0, 1]]}])))

# --- HTTP -----------------------------------------------------------------------------------
def req(method, target, body=None, headers=(), auth=None, close=True):
    lines = [f"{method} {target} HTTP/1.1", "Host: 127.0.0.1"]
    if auth:
        lines.append(f"Authorization: Bearer {auth}")
    if body is not None:
        lines += ["Content-Type: application/json", f"Content-Length: {len(body.encode())}"]
    lines += list(headers)
    if close:
        lines.append("Connection: close")
    return "\r\n".join(lines) + "\r\n\r\n" + (body or "")


S = "/api/v1/sessions/@SID@"
put("http", "health", req("GET", "/api/v1/health"))
put("http", "head-openapi", req("HEAD", "/api/v1/openapi.json"))
put("http", "metrics", req("GET", "/api/v1/metrics"))
put("http", "layouts", req("GET", "/api/v1/layouts"))
put("http", "create-session", req("POST", "/api/v1/sessions", json.dumps(
    {"layout": {"name": "g", "columns": ["C", "D"], "durations": [0.5], "column_width_m": 0.05,
                "row_height_m": 0.05}, "timbre": "banjo", "seed": 3, "realtime": False}), auth="@ADM@"))
put("http", "list-sessions", req("GET", "/api/v1/sessions", auth="@ADM@"))
put("http", "get-session", req("GET", S, auth="@OBS@"))
put("http", "demonstrate", req("POST", S + "/demonstration", '{"notes":[{"note":"D","duration":0.5}]}', auth="@TOK@"))
put("http", "demonstration-wav", req("GET", S + "/demonstration.wav", auth="@TOK@"))
put("http", "explore", req("POST", S + "/explore", '{"samples":3,"candidates":5,"strategy":"posterior"}', auth="@TOK@"))
put("http", "body", req("POST", S + "/body", '{"reaches":2}', auth="@TOK@"))
put("http", "imitate", req("POST", S + "/imitate", '{"repetitions":1}', auth="@TOK@"))
put("http", "stop", req("POST", S + "/stop", "{}", auth="@TOK@"))
put("http", "evaluation", req("GET", S + "/evaluation", auth="@TOK@"))
put("http", "curves", req("GET", S + "/curves", auth="@TOK@"))
put("http", "model-samples", req("GET", S + "/model/instrument/samples?n=5&goal=0", auth="@TOK@"))
put("http", "samples-page", req("GET", S + "/samples?limit=2&cursor=1", auth="@TOK@"))
put("http", "trials", req("GET", S + "/trials?token=@OBS@"))
put("http", "experiment", req("POST", "/api/v1/experiments", json.dumps(
    {"name": "progress", "seed": 1, "samples": 4, "layout": "unimodal"}), auth="@ADM@"))
put("http", "experiments", req("GET", "/api/v1/experiments?limit=3", auth="@ADM@"))
put("http", "static-index", req("GET", "/"))
put("http", "static-js", req("GET", "/js/app.js", headers=["If-None-Match: \"x\"", "Range: bytes=0-3"]))
put("http", "traversal", req("GET", "/../secret.txt"))
put("http", "traversal-encoded", req("GET", "/%2e%2e/secret.txt"))
put("http", "upgrade", req("GET", S + "/stream?token=@TOK@", headers=[
    "Upgrade: websocket", "Connection: Upgrade", "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
    "Sec-WebSocket-Version: 13", "Origin: http://127.0.0.1"], close=False))
put("http", "pipelined", req("GET", "/api/v1/health", close=False) + req("DELETE", S, auth="@OBS@", close=False)
    + req("GET", "/api/v1/nope"))
put("http", "chunked", "POST /api/v1/sessions HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer @ADM@\r\n"
    "Content-Type: application/json; charset=utf-8\r\nTransfer-Encoding: chunked\r\n\r\n"
    "5\r\n{\"see\r\n6\r\nd\":12}\r\n0\r\n\r\n")
put("http", "http10", "GET /api/v1/health HTTP/1.0\r\n\r\n")
put("http", "bad-json", req("POST", S + "/explore", '{"samples":[[[[', auth="@TOK@"))
put("http", "form-post", req("POST", "/api/v1/sessions", None, headers=[
    "Content-Type: application/x-www-form-urlencoded", "Origin: http://evil.example", "Content-Length: 0"]))

# --- WebSocket ------------------------------------------------------------------------------
put("ws", "authed-ping", b"\x00" + b'{"type":"ping"}')
put("ws", "authed-misc", b"\x00" + b'{"type":"hello"}\n--\nnot json\n--\n[1,2]\n--\n{"type":"ping","x":[{}]}')
put("ws", "auth-then-ping", b"\x01" + b'{"type":"auth","token":"@OBS@"}\n--\n{"type":"ping"}')
put("ws", "auth-bad", b"\x01" + b'{"type":"auth","token":"nope"}')
put("ws", "auth-missing", b"\x01" + b'{"type":"ping"}')


def frame(opcode, payload, fin=True, mask=b"\x01\x02\x03\x04"):
    head = bytes([(0x80 if fin else 0) | opcode])
    n = len(payload)
    if n < 126:
        head += bytes([0x80 | n])
    else:
        head += bytes([0x80 | 126]) + struct.pack(">H", n)
    masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    return head + mask + masked


put("ws", "raw-text", b"\x82" + frame(1, b'{"type":"ping"}'))
put("ws", "raw-fragmented", b"\x82" + frame(1, b'{"type":', fin=False) + frame(0, b'"ping"}'))
put("ws", "raw-binary-close", b"\x02" + frame(2, b"\x00\x01") + frame(8, struct.pack(">H", 1000) + b"bye"))
put("ws", "raw-bad-utf8", b"\x82" + frame(1, b"\xc3\x28"))
put("ws", "raw-unmasked", b"\x82" + b"\x81\x05hello")
