#!/usr/bin/env python3
"""A settle server that breaks the protocol in one way, for preload's fault tests.

Usage: faulty.py FAULT PIDFILE. It writes its pid and the pid of a helper child it starts (a
sleeping process in its group) to PIDFILE, answers the handshake (unless the fault is in the
handshake), and breaks the protocol in its answer to the first settle request (the other
replies are those of a rigid rod: positions = rest).
"""
import json
import subprocess
import sys
import time

fault, pidfile = sys.argv[1], sys.argv[2]
helper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
with open(pidfile, "w") as f:
    f.write(f"{__import__('os').getpid()} {helper.pid}\n")
sys.stderr.write(f"faulty server: fault {fault}\n")
sys.stderr.flush()


def send(obj_or_text):
    text = obj_or_text if isinstance(obj_or_text, str) else json.dumps(obj_or_text)
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


def rigid(msg):
    return {"batch": msg["batch"], "strands": [
        {"id": s["id"], "positions": s["rest"], "status": "converged"} for s in msg["strands"]]}


if fault == "exit_at_start":
    sys.stderr.write("faulty server: cannot open my licence file\n")
    sys.exit(3)
requests = 0
for line in sys.stdin:
    msg = json.loads(line)
    if msg["op"] == "hello":
        if fault == "bad_hello":
            send({"hello": "there"})
            continue
        if fault == "wrong_protocol":
            send({"protocol": 7, "name": "faulty", "batch": True})
            continue
        if fault == "hang_at_hello":
            time.sleep(600)
        send({"protocol": 1, "name": "faulty", "batch": True})
        continue
    if msg["op"] == "bye":
        break
    requests += 1
    reply = rigid(msg)
    if fault == "exit_mid_job":
        sys.stderr.write("faulty server: segmentation fault (simulated)\n")
        sys.exit(139)
    elif fault == "malformed":
        send("this is not json")
    elif fault == "truncated":
        sys.stdout.write(json.dumps(reply)[:40])
        sys.stdout.flush()
        sys.exit(0)
    elif fault == "wrong_strand_count":
        reply["strands"] = reply["strands"][:-1]
        send(reply)
    elif fault == "wrong_point_count":
        reply["strands"][0]["positions"] = reply["strands"][0]["positions"][:-1]
        send(reply)
    elif fault == "nan":
        # Python's json writes NaN, which is not JSON.
        reply["strands"][0]["positions"][1] = [float("nan"), 0.0, 0.0]
        send(json.dumps(reply))
    elif fault == "null_number":
        reply["strands"][0]["positions"][1] = [None, 0.0, 0.0]
        send(reply)
    elif fault == "unknown_status":
        reply["strands"][0]["status"] = "mostly_converged"
        send(reply)
    elif fault == "hang":
        time.sleep(600)
    elif fault == "error_beside_reply":
        reply["error"] = "GPU lost"
        send(reply)
    elif fault == "stderr_flood":
        # 2 MB of a progress bar redrawn with \r, then a line without a newline, then a hang.
        for i in range(100000):
            sys.stderr.write(f"\rsettling {i}/100000")
        sys.stderr.write("\nlast words " + "x" * 3_000_000)
        sys.stderr.flush()
        time.sleep(600)
    elif fault == "error_reply":
        send({"error": "out of GPU memory"})
        sys.exit(2)
    else:
        send(reply)
