#!/usr/bin/python3
"""tflite2onnx.py - build-time conversion of MediaPipe's face_landmark.tflite to ONNX.

Why: Debian bookworm has no TFLite runtime, onnxruntime or ncnn, and Arm NN
20.08 cannot parse PRELU; OpenCV 4.6's dnn module (libopencv-dnn-dev) runs
ONNX. So the flatbuffer is turned into ONNX once, at build time, with
Debian's python3-onnx, for exactly the operators this model uses:
DEQUANTIZE (float16 weights, folded into float32 initialisers here), CONV_2D,
DEPTHWISE_CONV_2D, PRELU, ADD, MAX_POOL_2D and PAD. Anything else is refused
with its name: a different model is not silently half-converted.

The flatbuffer is read by a small bounds-checked reader of the TFLite schema
fields used (no generated code). TFLite is NHWC, the ONNX graph is NCHW: the
input is `input` 1x3x192x192 (RGB in [0, 1]); outputs keep the TFLite names
(`conv2d_21`: 468 x (x, y, z) in crop pixels, `conv2d_31`: presence logit).
TF "SAME" padding becomes explicit pads: total = max((ceil(in/s) - 1) * s + k
- in, 0), the smaller half before.

--reference IN.f32 OUT.f32 runs the same flatbuffer with a plain numpy
interpreter (NHWC, straight from the TFLite semantics, not through the ONNX
graph) on IN (raw little-endian float32, 1x3x192x192 NCHW) and writes the
outputs in order (1404 + 1 float32), the oracle the tests compare OpenCV's
output to.

usage: tflite2onnx.py MODEL.tflite OUT.onnx
       tflite2onnx.py MODEL.tflite --reference IN.f32 OUT.f32
"""
import math
import struct
import sys

import numpy as np

# TFLite builtin operator codes and tensor types (schema.fbs)
OP_ADD, OP_CONV_2D, OP_DEPTHWISE_CONV_2D, OP_DEQUANTIZE = 0, 3, 4, 6
OP_MAX_POOL_2D, OP_PAD, OP_PRELU = 17, 34, 54
OP_NAMES = {OP_ADD: "ADD", OP_CONV_2D: "CONV_2D", OP_DEPTHWISE_CONV_2D: "DEPTHWISE_CONV_2D",
            OP_DEQUANTIZE: "DEQUANTIZE", OP_MAX_POOL_2D: "MAX_POOL_2D", OP_PAD: "PAD",
            OP_PRELU: "PRELU"}
TYPES = {0: np.float32, 1: np.float16, 2: np.int32, 3: np.uint8, 4: np.int64}
PAD_SAME, PAD_VALID = 0, 1
ACT_NONE, ACT_RELU, ACT_RELU6 = 0, 1, 3


class FormatError(Exception):
    pass


class Table:
    """One flatbuffer table at byte pos of buf; every read is bounds-checked."""

    def __init__(self, buf, pos):
        self.buf, self.pos = buf, pos
        self._check(pos, 4)
        vt = pos - struct.unpack_from("<i", buf, pos)[0]
        self._check(vt, 4)
        self.vt = vt
        self.vt_len = struct.unpack_from("<H", buf, vt)[0]
        self._check(vt, self.vt_len)

    def _check(self, at, n):
        if at < 0 or at + n > len(self.buf):
            raise FormatError("offset %d+%d outside the %d-byte file" % (at, n, len(self.buf)))

    def _field(self, i):
        o = 4 + 2 * i
        if o + 2 > self.vt_len:
            return 0
        return struct.unpack_from("<H", self.buf, self.vt + o)[0]

    def scalar(self, i, fmt, default=0):
        o = self._field(i)
        if not o:
            return default
        self._check(self.pos + o, struct.calcsize(fmt))
        return struct.unpack_from("<" + fmt, self.buf, self.pos + o)[0]

    def _indirect(self, i):
        o = self._field(i)
        if not o:
            return None
        at = self.pos + o
        self._check(at, 4)
        return at + struct.unpack_from("<I", self.buf, at)[0]

    def table(self, i):
        at = self._indirect(i)
        return None if at is None else Table(self.buf, at)

    def _vector(self, i):
        at = self._indirect(i)
        if at is None:
            return None, 0
        self._check(at, 4)
        return at + 4, struct.unpack_from("<I", self.buf, at)[0]

    def scalars(self, i, fmt):
        at, n = self._vector(i)
        if at is None:
            return []
        size = struct.calcsize(fmt)
        self._check(at, n * size)
        return list(struct.unpack_from("<%d%s" % (n, fmt), self.buf, at))

    def bytes(self, i):
        at, n = self._vector(i)
        if at is None:
            return b""
        self._check(at, n)
        return self.buf[at:at + n]

    def string(self, i):
        return self.bytes(i).decode("utf-8", "replace")

    def tables(self, i):
        at, n = self._vector(i)
        if at is None:
            return []
        self._check(at, 4 * n)
        return [Table(self.buf, at + 4 * k + struct.unpack_from("<I", self.buf, at + 4 * k)[0])
                for k in range(n)]


class Model:
    """The parts of a TFLite model this converter needs (subgraph 0)."""

    def __init__(self, path):
        buf = open(path, "rb").read()
        if len(buf) < 8 or buf[4:8] != b"TFL3":
            raise FormatError("%s: not a TFLite flatbuffer (no TFL3 identifier)" % path)
        root = Table(buf, struct.unpack_from("<I", buf, 0)[0])
        self.opcodes = [max(t.scalar(0, "b"), t.scalar(3, "i")) for t in root.tables(1)]
        buffers = [t.bytes(0) for t in root.tables(4)]
        graphs = root.tables(2)
        if not graphs:
            raise FormatError("%s: no subgraph" % path)
        g = graphs[0]
        self.tensors = []
        for t in g.tables(0):
            ttype = t.scalar(1, "b")
            if ttype not in TYPES:
                raise FormatError("tensor type %d not supported" % ttype)
            b = t.scalar(2, "I")
            data = buffers[b] if b < len(buffers) else b""
            shape = t.scalars(0, "i")
            arr = None
            if data:
                arr = np.frombuffer(data, dtype=TYPES[ttype]).copy()
                if arr.size != int(np.prod(shape)) if shape else 1:
                    raise FormatError("tensor %s: %d values for shape %s"
                                      % (t.string(3), arr.size, shape))
                arr = arr.reshape(shape)
            self.tensors.append({"name": t.string(3), "shape": shape, "data": arr})
        self.inputs = g.scalars(1, "i")
        self.outputs = g.scalars(2, "i")
        self.ops = []
        for o in g.tables(3):
            idx = o.scalar(0, "I")
            if idx >= len(self.opcodes):
                raise FormatError("operator code index %d out of range" % idx)
            code = self.opcodes[idx]
            if code not in OP_NAMES:
                raise FormatError("operator %d (builtin code %d) is not one of the 7 this "
                                  "converter knows (%s)" % (len(self.ops), code,
                                                            ", ".join(OP_NAMES.values())))
            self.ops.append({"code": code, "in": o.scalars(1, "i"), "out": o.scalars(2, "i"),
                             "opt": o.table(4)})
        for op in self.ops:
            for t in op["in"] + op["out"]:
                if t >= len(self.tensors):
                    raise FormatError("tensor index %d out of range" % t)


def opts(op):
    """Options of an operator as a dict (TFLite's defaults where absent)."""
    t, c = op["opt"], op["code"]
    get = (lambda i, f, d=0: d) if t is None else t.scalar
    if c == OP_CONV_2D:
        return {"pad": get(0, "b"), "sw": get(1, "i", 1), "sh": get(2, "i", 1),
                "act": get(3, "b"), "dw": get(4, "i", 1), "dh": get(5, "i", 1)}
    if c == OP_DEPTHWISE_CONV_2D:
        return {"pad": get(0, "b"), "sw": get(1, "i", 1), "sh": get(2, "i", 1),
                "mult": get(3, "i", 1), "act": get(4, "b"), "dw": get(5, "i", 1),
                "dh": get(6, "i", 1)}
    if c == OP_MAX_POOL_2D:
        return {"pad": get(0, "b"), "sw": get(1, "i", 1), "sh": get(2, "i", 1),
                "kw": get(3, "i", 1), "kh": get(4, "i", 1), "act": get(5, "b")}
    if c == OP_ADD:
        return {"act": get(0, "b")}
    return {}


def same_pads(n, k, s, d=1):
    """TF SAME padding of one axis: (before, after)."""
    ke = (k - 1) * d + 1
    total = max((math.ceil(n / s) - 1) * s + ke - n, 0)
    return total // 2, total - total // 2


def constants(m):
    """Tensor index -> float32 array for every constant (DEQUANTIZE folded)."""
    c = {i: t["data"].astype(np.float32) for i, t in enumerate(m.tensors)
         if t["data"] is not None and t["data"].dtype in (np.float16, np.float32)}
    for op in m.ops:
        if op["code"] == OP_DEQUANTIZE:
            c[op["out"][0]] = m.tensors[op["in"][0]]["data"].astype(np.float32)
    return c


def act_check(op, o):
    if o.get("act", 0) not in (ACT_NONE, ACT_RELU, ACT_RELU6):
        raise FormatError("operator %s: fused activation %d not supported"
                          % (OP_NAMES[op["code"]], o["act"]))


def nchw(shape):
    return [shape[0], shape[3], shape[1], shape[2]] if len(shape) == 4 else list(shape)


def to_onnx(m, out_path):
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    c = constants(m)
    names = {}

    def name(i):
        return names.get(i, "t%d_%s" % (i, m.tensors[i]["name"].replace("/", "_")))

    inp = m.inputs[0]
    shp = m.tensors[inp]["shape"]  # NHWC
    names[inp] = "input"
    for i in m.outputs:
        names[i] = m.tensors[i]["name"]
    nodes, inits, hw = [], [], {inp: (shp[1], shp[2])}

    def init(nm, arr):
        inits.append(numpy_helper.from_array(np.ascontiguousarray(arr, np.float32), nm))
        return nm

    def activation(op, o, y):
        act = o.get("act", 0)
        if act == ACT_NONE:
            return y
        z = y + "_pre"
        nodes[-1].output[0] = z
        if act == ACT_RELU:
            nodes.append(helper.make_node("Relu", [z], [y]))
        else:
            nodes.append(helper.make_node("Clip", [z], [y], min=0.0, max=6.0))
        return y

    for k, op in enumerate(m.ops):
        code, o = op["code"], opts(op)
        act_check(op, o)
        if code == OP_DEQUANTIZE:
            continue
        x, y = op["in"][0], op["out"][0]
        ins = op["in"]
        oshape = m.tensors[y]["shape"]
        if len(oshape) == 4:
            hw[y] = (oshape[1], oshape[2])
        if code in (OP_CONV_2D, OP_DEPTHWISE_CONV_2D):
            w = c[ins[1]]  # conv: O,KH,KW,I ; depthwise: 1,KH,KW,C*mult
            b = c[ins[2]] if len(ins) > 2 and ins[2] >= 0 else None
            kh, kw = w.shape[1], w.shape[2]
            h, wd = hw[x]
            if o["pad"] == PAD_SAME:
                pt, pb = same_pads(h, kh, o["sh"], o["dh"])
                pl, pr = same_pads(wd, kw, o["sw"], o["dw"])
            else:
                pt = pb = pl = pr = 0
            attrs = {"kernel_shape": [kh, kw], "strides": [o["sh"], o["sw"]],
                     "dilations": [o["dh"], o["dw"]], "pads": [pt, pl, pb, pr]}
            if code == OP_CONV_2D:
                wo = w.transpose(0, 3, 1, 2)
            else:
                wo = w.transpose(3, 0, 1, 2)  # C*mult,1,KH,KW
                attrs["group"] = int(m.tensors[x]["shape"][3])
            args = [name(x), init("w%d" % k, wo)]
            if b is not None:
                args.append(init("b%d" % k, b))
            nodes.append(helper.make_node("Conv", args, [name(y)], **attrs))
            activation(op, o, name(y))
        elif code == OP_PRELU:
            a = c[ins[1]]
            a = a.reshape(-1, 1, 1) if a.ndim == 3 else a
            nodes.append(helper.make_node("PRelu", [name(x), init("a%d" % k, a)], [name(y)]))
        elif code == OP_ADD:
            nodes.append(helper.make_node("Add", [name(ins[0]), name(ins[1])], [name(y)]))
            activation(op, o, name(y))
        elif code == OP_MAX_POOL_2D:
            h, wd = hw[x]
            if o["pad"] == PAD_SAME:
                pt, pb = same_pads(h, o["kh"], o["sh"])
                pl, pr = same_pads(wd, o["kw"], o["sw"])
            else:
                pt = pb = pl = pr = 0
            nodes.append(helper.make_node("MaxPool", [name(x)], [name(y)],
                                          kernel_shape=[o["kh"], o["kw"]],
                                          strides=[o["sh"], o["sw"]], pads=[pt, pl, pb, pr]))
            activation(op, o, name(y))
        elif code == OP_PAD:
            p = m.tensors[ins[1]]["data"].reshape(4, 2)  # NHWC (before, after)
            order = [0, 3, 1, 2]
            pads = [int(p[a, 0]) for a in order] + [int(p[a, 1]) for a in order]
            nodes.append(helper.make_node("Pad", [name(x)], [name(y)], pads=pads,
                                          mode="constant", value=0.0))
    graph = helper.make_graph(
        nodes, "face_landmark",
        [helper.make_tensor_value_info("input", TensorProto.FLOAT, [1, shp[3], shp[1], shp[2]])],
        [helper.make_tensor_value_info(names[i], TensorProto.FLOAT, nchw(m.tensors[i]["shape"]))
         for i in m.outputs],
        inits)
    # opset 9: Pad's pads are an attribute there, which OpenCV 4.6 reads
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 9)],
                              producer_name="scanfit tflite2onnx")
    model.ir_version = 4
    onnx.checker.check_model(model)
    onnx.save(model, out_path)


def reference(m, x_nchw):
    """Runs the flatbuffer on one NCHW input with numpy in NHWC; {output name: array}."""
    c = constants(m)
    v = dict(c)
    v[m.inputs[0]] = x_nchw.transpose(0, 2, 3, 1).astype(np.float32)

    def act(a, o):
        if o.get("act", 0) == ACT_RELU:
            return np.maximum(a, 0)
        if o.get("act", 0) == ACT_RELU6:
            return np.clip(a, 0, 6)
        return a

    def windows(x, kh, kw, o, fill):
        n, h, w, ch = x.shape
        pt, pb = same_pads(h, kh, o["sh"]) if o["pad"] == PAD_SAME else (0, 0)
        pl, pr = same_pads(w, kw, o["sw"]) if o["pad"] == PAD_SAME else (0, 0)
        xp = np.pad(x, ((0, 0), (pt, pb), (pl, pr), (0, 0)), constant_values=fill)
        oh = (h + pt + pb - kh) // o["sh"] + 1
        ow = (w + pl + pr - kw) // o["sw"] + 1
        out = np.empty((n, oh, ow, kh, kw, ch), np.float32)
        for i in range(kh):
            for j in range(kw):
                out[:, :, :, i, j, :] = xp[:, i:i + oh * o["sh"]:o["sh"],
                                           j:j + ow * o["sw"]:o["sw"], :]
        return out

    for op in m.ops:
        code, o, ins, y = op["code"], opts(op), op["in"], op["out"][0]
        if code == OP_DEQUANTIZE:
            continue
        x = v[ins[0]]
        if code == OP_CONV_2D:
            w = c[ins[1]]
            win = windows(x, w.shape[1], w.shape[2], o, 0.0)
            r = np.einsum("nhwijc,oijc->nhwo", win, w) + c[ins[2]]
            v[y] = act(r, o)
        elif code == OP_DEPTHWISE_CONV_2D:
            w = c[ins[1]][0]
            win = windows(x, w.shape[0], w.shape[1], o, 0.0)
            r = np.einsum("nhwijc,ijc->nhwc", win, w) + c[ins[2]]
            v[y] = act(r, o)
        elif code == OP_PRELU:
            a = c[ins[1]]
            v[y] = np.where(x >= 0, x, x * a)
        elif code == OP_ADD:
            v[y] = act(x + v[ins[1]], o)
        elif code == OP_MAX_POOL_2D:
            v[y] = act(windows(x, o["kh"], o["kw"], o, -np.inf).max(axis=(3, 4)), o)
        elif code == OP_PAD:
            p = m.tensors[ins[1]]["data"].reshape(4, 2)
            v[y] = np.pad(x, [tuple(int(q) for q in r) for r in p])
    return {m.tensors[i]["name"]: v[i].reshape(-1) for i in m.outputs}


def main(argv):
    try:
        if len(argv) == 3:
            to_onnx(Model(argv[1]), argv[2])
        elif len(argv) == 5 and argv[2] == "--reference":
            m = Model(argv[1])
            shp = m.tensors[m.inputs[0]]["shape"]
            x = np.fromfile(argv[3], dtype="<f4").reshape(1, shp[3], shp[1], shp[2])
            out = reference(m, x)
            np.concatenate([out[m.tensors[i]["name"]] for i in m.outputs]).astype("<f4") \
                .tofile(argv[4])
        else:
            sys.stderr.write(__doc__.split("usage: ")[1])
            return 2
    except (FormatError, OSError, KeyError, ValueError) as e:
        sys.stderr.write("tflite2onnx: %s: %s\n" % (argv[1], e))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
