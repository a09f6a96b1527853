"""pyopencl's generated scan and sort kernels, made once per device (opencl.Programs.made):
what the device builds (structures/light_trees_on_device.py) and the VPL generation
(tracing/vpls.py) use for prefix sums, compaction and the Morton sort."""
from __future__ import annotations

import numpy as np
import pyopencl as cl
import pyopencl.array as cla

from .opencl import Device

_TOTAL = "if (i + 1 == N) total[0] = item;"


def zeroed(queue: cl.CommandQueue, array: cla.Array) -> cl.Event:
    """Fill array with zero bytes (a buffer fill: no kernel to build, unlike Array.fill)."""
    return cl.enqueue_fill_buffer(queue, array.data, np.zeros(1, np.uint8), 0, array.nbytes)


def device_scans(device: Device) -> dict:
    """The kernels, by name (each called with pyopencl arrays and queue=):
    slots(flag, slot, total): slot = the exclusive prefix sum of the int32 flag, total[0] its sum;
    compact(gone, active, active_out): the entries of active where gone is 0, in order, into
        active_out;
    run_start(active, node_group, run_start): the first position of each position's run of one
        node_group[active[i]];
    sort: pyopencl's RadixSort of uint64 keys with int32 ids."""
    return device.programs.made("scans", _make)


def _make(context: cl.Context) -> dict:
    from pyopencl.algorithm import RadixSort
    from pyopencl.scan import GenericScanKernel
    sort = RadixSort(context, "__global ulong *keys, __global int *ids", key_expr="keys[i]",
                     sort_arg_names=["keys", "ids"], key_dtype=np.uint64)
    q = cl.CommandQueue(context)             # the sort builds its kernels on its first call
    sort(cla.to_device(q, np.zeros(2, np.uint64)), cla.to_device(q, np.zeros(2, np.int32)),
         key_bits=64, queue=q)
    return {
        "slots": GenericScanKernel(
            context, np.int32, arguments="__global const int *flag, __global int *slot, "
            "__global int *total", input_expr="flag[i]", scan_expr="a + b", neutral="0",
            output_statement="slot[i] = prev_item; " + _TOTAL),
        "compact": GenericScanKernel(
            context, np.int32, arguments="__global const int *gone, __global const int *active, "
            "__global int *active_out", input_expr="1 - gone[i]", scan_expr="a + b",
            neutral="0", output_statement="if (!gone[i]) active_out[prev_item] = active[i];"),
        "run_start": GenericScanKernel(
            context, np.int32, arguments="__global const int *active, "
            "__global const int *node_group, __global int *run_start",
            input_expr="(i == 0 || node_group[active[i]] != node_group[active[i - 1]]) ? i : 0",
            scan_expr="max(a, b)", neutral="0", output_statement="run_start[i] = item;"),
        "sort": sort,
    }
