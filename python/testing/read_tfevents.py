#!/usr/bin/env python3
"""Read TensorBoard event files back with the pinned `tensorboard` package.

Usage: python read_tfevents.py FILE_OR_DIR

Prints one JSON object on stdout:
    {"file_version": "brain.Event:2",
     "scalars": {tag: [[step, wall_time, value], ...]}}

A directory is read as one run: every file whose name contains "tfevents"
(tensorboard's own test), in name order; "file_version" is that of the first
file's first event.

CRC checking: tensorboard's `EventFileLoader.Load()` swallows
`DataLossError` (it treats a bad CRC like a partially written record and just
stops), so a corrupt file would silently read as a shorter one. This script
therefore pulls records from the same iterator the loader uses
(`event_file_loader._make_tf_record_iterator`, which without TensorFlow is
`tensorboard.compat.tensorflow_stub.pywrap_tensorflow.PyRecordReader_New`, and
checks the masked CRC32C of both the length and the data of every record), lets
`DataLossError` through, and then applies the loader's own read-time compat
layers (`data_compat` turns `simple_value` into a rank-0 float tensor with the
"scalars" plugin; `dataclass_compat`), exactly as `EventFileLoader.Load()` does.

Exit status 0 on success; 1 with one line on stderr for a corrupt, truncated
or unreadable file (or a record that is not an Event proto).
"""

import json
import logging
import os
import sys


def _event_files(path):
    from tensorboard.backend.event_processing import io_wrapper

    if os.path.isdir(path):
        names = sorted(os.listdir(path))
        files = [
            os.path.join(path, n)
            for n in names
            if io_wrapper.IsTensorFlowEventsFile(n)
            and os.path.isfile(os.path.join(path, n))
        ]
        if not files:
            raise FileNotFoundError("no tfevents file in %s" % path)
        return files
    if not os.path.isfile(path):
        raise FileNotFoundError("no such file: %s" % path)
    return [path]


def _scalar_of(value):
    """The float of a scalar Summary.Value, or None if it is not a scalar."""
    from tensorboard.util import tensor_util

    kind = value.WhichOneof("value")
    if kind == "simple_value":  # in case a compat layer left it alone
        return float(value.simple_value)
    if kind == "tensor":
        plugin = value.metadata.plugin_data.plugin_name
        arr = tensor_util.make_ndarray(value.tensor)
        if plugin == "scalars" or (plugin == "" and arr.size == 1):
            if arr.size != 1:
                return None
            return float(arr.reshape(()).item())
    return None


def read(path):
    from tensorboard import data_compat, dataclass_compat
    from tensorboard.backend.event_processing import event_file_loader
    from tensorboard.compat.proto import event_pb2

    file_version = None
    scalars = {}
    initial_metadata = {}  # per run, as EventFileLoader keeps it
    for file_path in _event_files(path):
        # Raises DataLossError on a bad CRC or a truncated record.
        for record in event_file_loader._make_tf_record_iterator(file_path):
            raw = event_pb2.Event.FromString(record)
            migrated = data_compat.migrate_event(raw)
            for event in dataclass_compat.migrate_event(
                migrated, initial_metadata
            ):
                if event.WhichOneof("what") == "file_version":
                    if file_version is None:
                        file_version = event.file_version
                    continue
                if not event.HasField("summary"):
                    continue
                for value in event.summary.value:
                    x = _scalar_of(value)
                    if x is not None:
                        scalars.setdefault(value.tag, []).append(
                            [int(event.step), float(event.wall_time), x]
                        )
    return {"file_version": file_version, "scalars": scalars}


def main(argv):
    if len(argv) != 2:
        print("usage: read_tfevents.py FILE_OR_DIR", file=sys.stderr)
        return 2
    logging.disable(logging.WARNING)  # tensorboard's "TensorFlow not found" noise
    try:
        result = read(argv[1])
    except Exception as e:  # DataLossError, DecodeError, OSError, ...
        msg = " ".join(str(e).split()) or repr(e)
        print("error: %s: %s" % (type(e).__name__, msg), file=sys.stderr)
        return 1
    print(json.dumps(result, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
