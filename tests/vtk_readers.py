#!/usr/bin/env python3
"""Consumes .vtu (and .pvtu) files and produces, on standard output, one JSON line per file with what
VTK's own XML reader and meshio read from it: the point count, and for each point array its
components and the sum of its values (float64), and each FieldData scalar.

Used by tests/integration/readers.rs. Exits 3 when `vtk` or `meshio` cannot be imported
(`pip install vtk meshio`), 1 when VTK cannot read a file; a file meshio cannot read gets
`"meshio": {"error": "..."}`.
"""
import json
import sys

try:
    import meshio
    import numpy as np
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy
except ImportError as e:
    print(f"missing module: {e}", file=sys.stderr)
    sys.exit(3)


def with_vtk(path):
    if path.endswith(".pvtu"):
        reader = vtk.vtkXMLPUnstructuredGridReader()
    else:
        reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(path)
    reader.Update()
    if reader.GetErrorCode() != 0 or reader.GetOutput() is None:
        raise RuntimeError(f"VTK could not read {path}")
    grid = reader.GetOutput()
    points = grid.GetNumberOfPoints()
    out = {"points": points, "cells": grid.GetNumberOfCells(), "arrays": {}, "fields": {}}
    if points:
        out["arrays"]["Points"] = summary(vtk_to_numpy(grid.GetPoints().GetData()))
    data = grid.GetPointData()
    for i in range(data.GetNumberOfArrays()):
        out["arrays"][data.GetArrayName(i)] = summary(vtk_to_numpy(data.GetArray(i)))
    fields = grid.GetFieldData()
    for i in range(fields.GetNumberOfArrays()):
        out["fields"][fields.GetArrayName(i)] = float(vtk_to_numpy(fields.GetArray(i))[0])
    return out


def with_meshio(path):
    try:
        mesh = meshio.read(path)
    except Exception as e:  # meshio raises many kinds; the message is what matters
        return {"error": f"{type(e).__name__}: {e}"}
    out = {"points": int(mesh.points.shape[0]), "arrays": {"Points": summary(mesh.points)}}
    for name, values in mesh.point_data.items():
        out["arrays"][name] = summary(values)
    out["fields"] = {k: float(np.asarray(v).ravel()[0]) for k, v in mesh.field_data.items()}
    return out


def summary(values):
    values = np.asarray(values)
    components = 1 if values.ndim == 1 else int(values.shape[1])
    return {"components": components, "dtype": str(values.dtype), "sum": float(values.astype(np.float64).sum())}


def main():
    for path in sys.argv[1:]:
        try:
            line = {"file": path, "vtk": with_vtk(path), "meshio": with_meshio(path)}
        except RuntimeError as e:
            print(e, file=sys.stderr)
            sys.exit(1)
        print(json.dumps(line))


if __name__ == "__main__":
    main()
