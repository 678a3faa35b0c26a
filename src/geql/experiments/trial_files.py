"""A trial's file: its per-episode columns as one Parquet table, its identity in the metadata.

The identity (spec hash, config, trial index, column list, the worker's environment) is JSON
under the ``geql.trial`` key of the schema metadata, and the pages carry CRC checksums, so a
file that is damaged, truncated or not geql's is told apart from a good one before any of its
numbers is used. Where the file lives and whether it fits a manifest is the store's business
(:mod:`geql.experiments.store`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from geql.errors import CorruptFileError
from geql.experiments.layout import CORE_COLUMNS

_META_KEY = b"geql.trial"


# The Arrow types a trial file may hold (what columns_to_table writes); anything else, an
# extension type above all (whose deserializer may be arbitrary code), is refused unread.
def _plain_number(kind: pa.DataType) -> bool:
    return pa.types.is_integer(kind) or pa.types.is_floating(kind) or pa.types.is_boolean(kind)


def _names_extension(field: pa.Field) -> bool:
    """Whether ``field`` asks for an extension type (geql writes no field metadata)."""
    return any(key.startswith(b"ARROW:extension") for key in (field.metadata or {}))


def _allowed_type(kind: pa.DataType) -> bool:
    if pa.types.is_fixed_size_list(kind) or pa.types.is_list(kind):
        return _plain_number(kind.value_type)
    return _plain_number(kind)


def columns_to_table(columns: dict[str, np.ndarray]) -> pa.Table:
    """Arrow table of per-episode columns.

    2-D arrays (episodes, k) become fixed-size lists; object arrays of float arrays (per-step
    values, one array per episode) become variable-size lists.
    """
    arrays = {}
    for name, values in columns.items():
        values = np.asarray(values)
        if values.dtype == object:
            arrays[name] = pa.array(
                [np.asarray(v, dtype=np.float64) for v in values], type=pa.list_(pa.float64())
            )
        elif values.ndim == 1:
            arrays[name] = pa.array(values)
        elif values.ndim == 2:
            flat = pa.array(np.ascontiguousarray(values).reshape(-1))
            arrays[name] = pa.FixedSizeListArray.from_arrays(flat, values.shape[1])
        else:
            raise ValueError(f"column {name!r} must be 1-D or 2-D, got shape {values.shape}")
    return pa.table(arrays)


def table_to_columns(table: pa.Table) -> dict[str, np.ndarray]:
    """Inverse of :func:`columns_to_table`."""
    columns = {}
    for name in table.column_names:
        chunked = table.column(name).combine_chunks()
        if pa.types.is_fixed_size_list(chunked.type):
            width = chunked.type.list_size
            columns[name] = chunked.flatten().to_numpy(zero_copy_only=False).reshape(-1, width)
        elif pa.types.is_list(chunked.type):
            offsets = chunked.offsets.to_numpy()
            flat = chunked.values.to_numpy(zero_copy_only=False).astype(np.float64)
            ragged = np.empty(len(chunked), dtype=object)
            ragged[:] = [flat[offsets[i] : offsets[i + 1]] for i in range(len(chunked))]
            columns[name] = ragged
        else:
            columns[name] = chunked.to_numpy(zero_copy_only=False)
    return columns


def encode_trial(columns: dict[str, np.ndarray], identity: dict[str, Any]) -> bytes:
    """The file of a trial: ``columns`` with ``identity`` and the column list as its record."""
    table = columns_to_table(columns)
    identity = {**identity, "columns": table.column_names}
    table = table.replace_schema_metadata({_META_KEY: json.dumps(identity).encode()})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="none", write_page_checksum=True)
    return sink.getvalue().to_pybytes()


def decode_trial(path: Path, data: bytes) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A trial file's columns and identity record; a CorruptFileError unless it is whole.

    Checked: Parquet structure and page CRCs, the identity record, the column list against it,
    and the core columns' presence and dtypes. ``path`` names the file in messages.
    """
    try:
        parquet = pq.ParquetFile(pa.BufferReader(data), page_checksum_verification=True)
        # The schema is checked before any column is read: only plain numbers and lists
        # of them, never an extension type (pyarrow >= 14.0.1 no longer unpickles those,
        # CVE-2023-47248; the check keeps it so whatever pyarrow does).
        odd = [
            f"{f.name}: {f.type}"
            for f in parquet.schema_arrow
            if not _allowed_type(f.type) or _names_extension(f)
        ]
        if odd:
            raise CorruptFileError(f"{path}: not a geql trial file (columns {odd})")
        table = parquet.read()
        identity = json.loads((table.schema.metadata or {})[_META_KEY])
        if not isinstance(identity, dict):
            raise ValueError("its geql.trial record is not a JSON object")
    except CorruptFileError:
        raise
    except (OSError, KeyError, ValueError, RecursionError, pa.ArrowException) as error:
        raise CorruptFileError(f"{path}: not a readable trial file ({error})") from error
    if identity.get("columns") != table.column_names:
        raise CorruptFileError(
            f"{path}: its columns {table.column_names} differ from its own record"
        )
    columns = table_to_columns(table)
    damage = [
        f"column {name!r} is missing or not {np.dtype(dtype)}"
        for name, dtype in CORE_COLUMNS.items()
        if name not in columns or columns[name].dtype != dtype
    ]
    if damage:
        raise CorruptFileError(f"{path}: " + "; ".join(damage))
    return columns, identity
