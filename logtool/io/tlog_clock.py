"""The time base of a .tlog: the vehicle's own clock, receive time only where it has none.

A ground station stamps each record when it arrives, and telemetry arrives in bursts, so receive
times say little about when the autopilot sampled a value. Messages the autopilot sends with
`time_boot_ms` (or a boot-clock `time_usec`) carry that time; every other message (HEARTBEAT,
SYS_STATUS, other senders' messages) is placed on the vehicle clock through the nearest timed
messages around it in the stream, moved by its receive-time distance from the one before and
kept between the two.

Reboots and the 49.7-day wrap of `time_boot_ms` show as the clock jumping back by more than
REBOOT_S for good: the log clock then continues from the receive time since the last message
before the jump. A single message whose clock is that far back while the next ones are not is
a stale value, not a reboot, and is placed as an untimed one.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from logtool.io.mavlink_frames import OK, Frames

REBOOT_S: Final = 5.0  # the vehicle clock going back by more than this is a reboot or wrap
BOOT_USEC_MAX: Final = 1e14  # time_usec above this [us] (3 years) is UNIX time, not boot time
AGREE_S: Final = 0.5  # a time_usec message type is on the boot clock if its median is this close


def log_times(recv: np.ndarray, boot: np.ndarray) -> tuple[np.ndarray, int]:
    """Return each frame's time [s] on the vehicle clock, and the number of reboots/wraps seen.

    Args:
        recv: Receive time of each frame [s], stream order, shape (n,).
        boot: The vehicle clock of each frame [s], NaN where the frame carries none, shape (n,).

    Returns:
        Times [s] (an arbitrary origin; the caller subtracts the log start) and the reboot count.
        Without any vehicle clock the times are the receive times.
    """
    recv = np.where(np.isfinite(recv), recv, np.nan)
    timed = np.flatnonzero(np.isfinite(boot))
    if not len(timed):
        return recv.copy(), 0
    vt = boot[timed].astype(np.float64)
    keep = np.ones(len(vt), dtype=bool)
    starts = [0]
    for i in np.flatnonzero(np.diff(vt) < -REBOOT_S) + 1:  # a few per log at most
        ref = vt[starts[-1]:i][keep[starts[-1]:i]].max(initial=-np.inf)
        if i + 1 < len(vt) and vt[i + 1] > ref - REBOOT_S:
            keep[i] = False  # one stale value: the clock carries on after it
        else:
            starts.append(int(i))
    starts = np.searchsorted(np.flatnonzero(keep), starts)  # segment starts among those kept
    timed, vt = timed[keep], vt[keep]
    rt = recv[timed]
    t = vt.copy()
    for k in range(1, len(starts)):  # each new boot continues from the receive time
        s, e = int(starts[k]), int(starts[k + 1]) if k + 1 < len(starts) else len(vt)
        gap = rt[s] - rt[s - 1]
        t[s:e] += float(np.max(t[:s])) + (gap if np.isfinite(gap) and gap > 0 else 0.0) - vt[s]
    clock = np.maximum.accumulate(t)
    out = np.empty(len(recv), dtype=np.float64)
    out[timed] = t
    others = np.setdiff1d(np.arange(len(recv)), timed, assume_unique=True)
    if len(others):
        after = np.searchsorted(timed, others)  # the next timed frame; after - 1 the one before
        a, b = np.clip(after - 1, 0, len(timed) - 1), np.clip(after, 0, len(timed) - 1)
        with np.errstate(invalid='ignore'):
            since = np.nan_to_num(recv[others] - rt[a], nan=0.0, posinf=0.0, neginf=0.0)
            until = np.nan_to_num(rt[b] - recv[others], nan=0.0, posinf=0.0, neginf=0.0)
        upper = np.where(after >= len(timed), np.inf, clock[b])
        between = np.clip(clock[a] + np.maximum(since, 0.0), clock[a], upper)
        out[others] = np.where(after == 0, clock[b] - np.maximum(until, 0.0), between)
    return out, len(starts) - 1


def boot_seconds(name: str, columns: dict[str, np.ndarray]) -> tuple[np.ndarray | None, str]:
    """Return the vehicle-clock time [s] a message type carries (NaN where unset) and its kind.

    time_boot_ms is the boot clock; time_usec only where it is small enough to be one (PX4 and
    ArduPilot send UNIX time there too) and not a GPS message's last-fix time. Zero is unset.
    Kind: 'ms', 'us' or '' (none).
    """
    if 'time_boot_ms' in columns:
        v = columns['time_boot_ms'].astype(np.float64)
        return np.where(v > 0, v * 1e-3, np.nan), 'ms'
    if 'time_usec' in columns and not name.startswith(('GPS', 'HIL_GPS')):
        v = columns['time_usec'].astype(np.float64)
        return np.where((v > 0) & (v < BOOT_USEC_MAX), v * 1e-6, np.nan), 'us'
    return None, ''


def agrees(recv: np.ndarray, boot_ms: np.ndarray, candidate: np.ndarray, where: np.ndarray,
           ) -> bool:
    """True if a time_usec stream (`candidate` at frames `where`) runs on the time_boot_ms clock.

    The offset receive minus vehicle time of the time_boot_ms frames is interpolated at the
    candidate's frames; the candidate agrees if its median distance is below AGREE_S.
    """
    ok = np.flatnonzero(np.isfinite(boot_ms) & np.isfinite(recv))
    sel = np.isfinite(candidate) & np.isfinite(recv[where])
    if len(ok) < 2 or not np.any(sel):
        return len(ok) < 2 and bool(np.any(sel))
    offset = recv[ok] - boot_ms[ok]
    expected = recv[where][sel] - np.interp(where[sel], ok, offset)
    return bool(np.median(np.abs(candidate[sel] - expected)) < AGREE_S)


def frame_times(frames: Frames, groups: dict[str, list[tuple[np.ndarray, dict]]],
                 sender: np.ndarray, autopilot: int | None) -> tuple[np.ndarray, int]:
    """Return every frame's t [s] from the first message (NaN for non-messages), and reboots."""
    n = len(frames.kind)
    boot = np.full(n, np.nan)
    usec: list[tuple[np.ndarray, np.ndarray]] = []
    for name, g in groups.items():
        for idx, cols in g:
            value, kind = boot_seconds(name, cols)
            if value is None:
                continue
            if autopilot is None:  # no HEARTBEAT names the autopilot: the first timed sender
                autopilot = int(sender[idx[0]])
            mine = sender[idx] == autopilot
            if kind == 'ms':
                boot[idx[mine]] = value[mine]
            else:
                usec.append((idx[mine], value[mine]))
    recv = frames.stamp.astype(np.float64) * 1e-6
    ms_only = boot.copy()
    for idx, value in usec:  # boot-clock time_usec streams only where they agree with it
        if len(idx) and agrees(recv, ms_only, value, idx):
            boot[idx] = value
    ok = np.flatnonzero(frames.kind == OK)
    times, reboots = log_times(recv[ok], boot[ok])
    t = np.full(n, np.nan)
    t[ok] = times - np.min(times)
    return t, reboots
