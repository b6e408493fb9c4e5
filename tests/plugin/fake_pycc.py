"""A stand-in for CloudCompare-PythonRuntime's ``pycc`` module, for tests without CloudCompare.

Every public name below is taken from ``pycc-api.txt`` (the listing read off a real
CloudCompare 2.13+/PythonRuntime build): class names, method names and parameter names.
Nothing public is invented; test-only hooks start with an underscore. The behaviour
follows the listing's notes: ``points()`` is a read-only float32 view, ``addScalarField``
raises on a duplicate name, ``getScalarFieldIndexByName`` returns -1 when absent,
``asArray()`` is a writable view and ``toArray()`` a float64 copy.

Use :func:`make_pycc` to get a fresh module (no state shared between tests):

``sf_api``
    ``"both"`` (the listed build), ``"asArray"`` (2.13: writable view, no ``toArray``)
    or ``"toArray"`` (newer builds: copy only, no ``asArray``).
``mode``
    ``"gui"``: ``GetInstance()`` is a :class:`ccPythonInstance` with a selection;
    ``"cmdline"``: ``GetInstance()`` is the :class:`ccCommandLineInterface` and
    ``GetGUIInstance()`` is None (as observed in ``-SILENT -PYTHON_SCRIPT`` mode).
"""

from __future__ import annotations

import enum
import json
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

SF_APIS = ("both", "asArray", "toArray")


def make_pycc(*, sf_api: str = "both", mode: str = "gui") -> types.ModuleType:
    """Build a fresh fake ``pycc`` module.

    Parameters
    ----------
    sf_api : {"both", "asArray", "toArray"}
        Which scalar-field reading API the build has.
    mode : {"gui", "cmdline"}
        Whether ``GetInstance()`` is the GUI instance or the command-line interface.
    """
    if sf_api not in SF_APIS:
        raise ValueError(f"sf_api must be one of {SF_APIS}, got {sf_api!r}")
    if mode not in ("gui", "cmdline"):
        raise ValueError(f"mode must be 'gui' or 'cmdline', got {mode!r}")

    mod = types.ModuleType("pycc")
    mod.__file__ = __file__
    log: list[tuple[str, str]] = []
    uid = iter(range(1, 1 << 30))

    def _typed(fn: str, *checks: tuple[Any, Any]) -> None:
        """pybind11's overload check: a wrong argument type is a TypeError."""
        for value, kinds in checks:
            if not isinstance(value, kinds) or (kinds is str and isinstance(value, bool)):
                raise TypeError(f"{fn}(): incompatible function arguments")

    def _write_entity(entity: Any, path: Path) -> None:
        """What a save keeps, as text (the real BIN is binary): name, points, fields,
        children."""
        fields = [entity.getScalarFieldName(i) for i in range(entity.getNumberOfScalarFields())]
        kids = [entity.getChild(i).getName() for i in range(entity.getChildrenNumber())]
        path.write_text(json.dumps({"name": entity.getName(), "n_points": entity.size(),
                                    "fields": fields, "children": kids}))
        mod._saved.append(str(path))

    # ---------------------------------------------------------------- cccorelib vectors
    class CCVector3:
        def __init__(self, *args: float) -> None:
            if args and len(args) != 3:
                raise TypeError("CCVector3() takes no or 3 arguments")
            self._v = np.array(args or (0.0, 0.0, 0.0), dtype=np.float32)

        x = property(lambda s: float(s._v[0]))
        y = property(lambda s: float(s._v[1]))
        z = property(lambda s: float(s._v[2]))

        def __getitem__(self, i: int) -> float:
            return float(self._v[i])

        def __repr__(self) -> str:
            return f"<CCVector3({self.x}, {self.y}, {self.z})>"

        def normalize(self) -> None:
            n = float(np.linalg.norm(self._v))
            if n > 0:
                self._v = self._v / n

    class CCVector3d(CCVector3):
        def __init__(self, *args: float) -> None:
            super().__init__(*args)
            self._v = np.array(args or (0.0, 0.0, 0.0), dtype=np.float64)

    class DEPENDENCY_FLAGS(enum.IntEnum):
        DP_NONE = 0
        DP_NOTIFY_OTHER_ON_DELETE = 1
        DP_NOTIFY_OTHER_ON_UPDATE = 2
        DP_DELETE_OTHER = 8
        DP_PARENT_OF_OTHER = 24

    # ---------------------------------------------------------------- scalar fields
    class ScalarFieldView:
        def __init__(self, sf: ScalarField) -> None:
            self._sf = sf

        def __getitem__(self, key: Any) -> Any:
            return self._sf._values[key].copy()

        def __setitem__(self, key: Any, value: Any) -> None:
            self._sf._values[key] = np.asarray(value, dtype=np.float64)

        def __len__(self) -> int:
            return int(self._sf._values.size)

    class ScalarField:
        def __init__(self, name: str) -> None:
            self._name = str(name)
            self._values = np.zeros(0, dtype=np.float32)  # stored as float32, like CC
            self._min = 0.0
            self._max = 0.0

        def getName(self) -> str:
            return self._name

        def setName(self, arg0: str) -> None:
            self._name = str(arg0)

        def size(self) -> int:
            return int(self._values.size)

        def __len__(self) -> int:
            return int(self._values.size)

        def __getitem__(self, arg0: Any) -> Any:
            return self._values[arg0]

        def __setitem__(self, arg0: Any, arg1: Any) -> None:
            self._values[arg0] = arg1

        def __repr__(self) -> str:
            return f"<ScalarField(name={self._name!r}, size={self.size()})>"

        def getValue(self, index: int) -> float:
            return float(self._values[index])

        def setValue(self, index: int, value: float) -> None:
            self._values[index] = value

        def fill(self, fillValue: float = 0) -> None:
            self._values[:] = fillValue

        def resize(self, count: int, valueForNewElements: float = 0) -> None:
            old = self._values
            self._values = np.full(int(count), valueForNewElements, dtype=np.float32)
            self._values[: min(old.size, int(count))] = old[: int(count)]

        def computeMinAndMax(self) -> None:
            finite = self._values[np.isfinite(self._values)]
            self._min = float(finite.min()) if finite.size else 0.0
            self._max = float(finite.max()) if finite.size else 0.0

        def getMin(self) -> float:
            return self._min

        def getMax(self) -> float:
            return self._max

    if sf_api in ("both", "asArray"):
        ScalarField.asArray = lambda self: ScalarFieldView(self)  # type: ignore[attr-defined]
    if sf_api in ("both", "toArray"):
        ScalarField.toArray = lambda self: self._values.astype(np.float64)  # type: ignore[attr-defined]

    class ccScalarField(ScalarField):
        def __init__(self, name: str) -> None:
            super().__init__(name)
            self._ramp_steps = 256

        def setColorRampSteps(self, steps: int) -> None:
            self._ramp_steps = int(min(max(int(steps), 2), 1024))

        def getColorRampSteps(self) -> int:
            return self._ramp_steps

    # ---------------------------------------------------------------- entity tree
    class ccDrawableObject:
        def __init__(self) -> None:
            self._visible = True
            self._sf_shown = False
            self._colors_shown = False

        def setVisible(self, state: bool) -> None:
            self._visible = bool(state)

        def isVisible(self) -> bool:
            return self._visible

        def showSF(self, state: bool) -> None:
            self._sf_shown = bool(state)

        def sfShown(self) -> bool:
            return self._sf_shown

        def showColors(self, state: bool) -> None:
            self._colors_shown = bool(state)

        def colorsShown(self) -> bool:
            return self._colors_shown

        def hasScalarFields(self) -> bool:
            return False

    class ccObject:
        def __init__(self, name: str = "") -> None:
            self._name = str(name)
            self._enabled = True
            self._meta: dict[str, Any] = {}
            self._uid = next(uid)

        def getName(self) -> str:
            return self._name

        def setName(self, name: str) -> None:
            self._name = str(name)

        def getUniqueID(self) -> int:
            return self._uid

        def setEnabled(self, state: bool) -> None:
            self._enabled = bool(state)

        def isEnabled(self) -> bool:
            return self._enabled

        def hasMetaData(self, key: str) -> bool:
            return key in self._meta

        def getMetaData(self, key: str) -> Any:
            return self._meta.get(key)

        def setMetaData(self, key: str, data: Any) -> None:
            self._meta[key] = data

        def removeMetaData(self, key: str) -> bool:
            return self._meta.pop(key, None) is not None

    class ccHObject(ccObject, ccDrawableObject):
        def __init__(self, name: str = "", uniqueID: int = 4294967295) -> None:
            ccObject.__init__(self, name)
            ccDrawableObject.__init__(self)
            self._children: list[ccHObject] = []
            self._parent: ccHObject | None = None

        def addChild(self, child: Any, dependencyFlags: Any = DEPENDENCY_FLAGS.DP_PARENT_OF_OTHER,
                     insertIndex: int = -1) -> bool:
            if not isinstance(child, ccHObject) or child is self or child in self._children:
                return False
            if insertIndex < 0:
                self._children.append(child)
            else:
                self._children.insert(insertIndex, child)
            child._parent = self
            return True

        def getChildrenNumber(self) -> int:
            return len(self._children)

        def getChild(self, child: int) -> Any:
            return self._children[child] if 0 <= child < len(self._children) else None

        def getChildIndex(self, child: ccHObject) -> int:
            return self._children.index(child) if child in self._children else -1

        def getFirstChild(self) -> Any:
            return self._children[0] if self._children else None

        def getLastChild(self) -> Any:
            return self._children[-1] if self._children else None

        def getParent(self) -> Any:
            return self._parent

        def detachChild(self, child: Any) -> None:
            if child in self._children:
                self._children.remove(child)
                child._parent = None

        def detachAllChildren(self) -> None:
            for c in self._children:
                c._parent = None
            self._children = []

        def getChildCountRecursive(self) -> int:
            return sum(1 + c.getChildCountRecursive() for c in self._children)

        def isGroup(self) -> bool:
            return type(self) is ccHObject

        def find(self, uniqueID: int) -> Any:
            if self._uid == uniqueID:
                return self
            for c in self._children:
                hit = c.find(uniqueID)
                if hit is not None:
                    return hit
            return None

        def isAncestorOf(self, anObject: ccHObject) -> bool:
            p = anObject._parent
            while p is not None:
                if p is self:
                    return True
                p = p._parent
            return False

    class ccShiftedObject(ccHObject):
        def __init__(self, name: str = "") -> None:
            super().__init__(name)
            self._shift = np.zeros(3, dtype=np.float64)
            self._scale = 1.0

        def getGlobalShift(self) -> CCVector3d:
            return CCVector3d(*self._shift)

        def setGlobalShift(self, *args: Any) -> None:
            if len(args) == 1:
                v = args[0]
                self._shift = np.array([v.x, v.y, v.z], dtype=np.float64)
            else:
                self._shift = np.array(args, dtype=np.float64)

        def getGlobalScale(self) -> float:
            return self._scale

        def setGlobalScale(self, scale: float) -> None:
            self._scale = float(scale)

        def isShifted(self) -> bool:
            return bool(np.any(self._shift != 0) or self._scale != 1.0)

        def copyGlobalShiftAndScale(self, s: ccShiftedObject) -> None:
            self._shift = s._shift.copy()
            self._scale = s._scale

    class ccGenericPointCloud(ccShiftedObject):
        pass

    class ccPointCloud(ccGenericPointCloud):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            if len(args) == 3:
                super().__init__("")
                xs, ys, zs = (np.asarray(a, dtype=np.float32).ravel() for a in args)
                if not xs.size == ys.size == zs.size:
                    raise ValueError("xs, ys, zs must have the same length")
                self._xyz = np.stack([xs, ys, zs], axis=1)
            else:
                name = args[0] if args else kwargs.get("name", "")
                super().__init__(name)
                self._xyz = np.zeros((0, 3), dtype=np.float32)
            self._sfs: list[ccScalarField] = []
            self._displayed_sf = -1
            self._sf_scale_shown = False
            self._point_size = 0

        def __len__(self) -> int:
            return int(self._xyz.shape[0])

        def __repr__(self) -> str:
            return f"<ccPointCloud(name={self._name!r}, {len(self)} points)>"

        def size(self) -> int:
            return int(self._xyz.shape[0])

        def points(self) -> np.ndarray:
            view = self._xyz.view()
            view.flags.writeable = False
            return view

        def addPoints(self, arg0: Any, arg1: Any, arg2: Any) -> None:
            new = np.stack([np.asarray(a, dtype=np.float32).ravel() for a in (arg0, arg1, arg2)],
                           axis=1)
            self._xyz = np.concatenate([self._xyz, new])

        # scalar fields
        def getNumberOfScalarFields(self) -> int:
            return len(self._sfs)

        def hasScalarFields(self) -> bool:
            return bool(self._sfs)

        def getScalarFieldIndexByName(self, name: str) -> int:
            for i, sf in enumerate(self._sfs):
                if sf.getName() == name:
                    return i
            return -1

        def getScalarFieldName(self, index: int) -> str:
            return self._sfs[index].getName()

        def getScalarField(self, index: int) -> Any:
            return self._sfs[index] if 0 <= index < len(self._sfs) else None

        def addScalarField(self, name: str, values: Any = None) -> int:
            if self.getScalarFieldIndexByName(name) >= 0:
                raise RuntimeError("Failed to add scalar field")
            sf = ccScalarField(name)
            sf.resize(self.size())
            if values is not None:
                arr = np.asarray(values, dtype=np.float64)
                if arr.size != self.size():
                    raise ValueError("value must have the same len as the poinc cloud size")
                sf._values[:] = arr
            self._sfs.append(sf)
            return len(self._sfs) - 1

        def deleteScalarField(self, index: int) -> None:
            if not 0 <= index < len(self._sfs):
                return
            # like CCCoreLib: the last field takes the deleted one's place
            last = len(self._sfs) - 1
            displayed = self._sfs[self._displayed_sf] if self._displayed_sf >= 0 else None
            self._sfs[index] = self._sfs[last]
            self._sfs.pop()
            if displayed is None or displayed not in self._sfs:
                self._displayed_sf = -1
            else:
                self._displayed_sf = self._sfs.index(displayed)

        def deleteAllScalarFields(self) -> None:
            self._sfs = []
            self._displayed_sf = -1

        def renameScalarField(self, index: int, newName: str) -> bool:
            if self.getScalarFieldIndexByName(newName) >= 0:
                return False
            self._sfs[index].setName(newName)
            return True

        def setCurrentDisplayedScalarField(self, index: int) -> None:
            self._displayed_sf = int(index) if 0 <= index < len(self._sfs) else -1

        def getCurrentDisplayedScalarFieldIndex(self) -> int:
            return self._displayed_sf

        def getCurrentDisplayedScalarField(self) -> Any:
            return self._sfs[self._displayed_sf] if self._displayed_sf >= 0 else None

        def showSFColorsScale(self, state: bool) -> None:
            self._sf_scale_shown = bool(state)

        def sfColorScaleShown(self) -> bool:
            return self._sf_scale_shown

        def setPointSize(self, size: int) -> None:
            self._point_size = int(size)

    class ccGLMatrix:
        def __init__(self) -> None:
            self._m = np.eye(4, dtype=np.float32)

        def __getitem__(self, arg0: tuple[int, int]) -> float:
            return float(self._m[arg0])

        def asArray(self) -> np.ndarray:
            return self._m  # the real one is a view on the matrix, too

        def toIdentity(self) -> None:
            self._m = np.eye(4, dtype=np.float32)

        def setTranslation(self, Tr: CCVector3) -> None:
            self._m[:3, 3] = (Tr.x, Tr.y, Tr.z)

        def getTranslationAsVec3D(self) -> CCVector3:
            return CCVector3(*(float(v) for v in self._m[:3, 3]))

        def clearTranslation(self) -> None:
            self._m[:3, 3] = 0

    class ccSensor(ccHObject):
        def __init__(self, arg0: str) -> None:
            super().__init__(arg0)
            self._rigid = ccGLMatrix()

        def getRigidTransformation(self) -> ccGLMatrix:
            out = ccGLMatrix()
            out._m = self._rigid._m.copy()
            return out

        def setRigidTransformation(self, mat: ccGLMatrix) -> None:
            self._rigid = ccGLMatrix()
            self._rigid._m = mat._m.copy()

    class ccGBLSensor(ccSensor):
        class ROTATION_ORDER(enum.IntEnum):
            YAW_THEN_PITCH = 0
            PITCH_THEN_YAW = 1

        YAW_THEN_PITCH = ROTATION_ORDER.YAW_THEN_PITCH
        PITCH_THEN_YAW = ROTATION_ORDER.PITCH_THEN_YAW

        def __init__(self, rotOrder: Any = 0) -> None:
            super().__init__("TLS/GBL")

    class ccGenericMesh(ccHObject):
        pass

    class ccMesh(ccGenericMesh):
        def __init__(self, vertices: ccGenericPointCloud, uniquedID: int = 4294967295) -> None:
            super().__init__("Mesh")
            if not isinstance(vertices, ccGenericPointCloud):
                raise TypeError("ccMesh(vertices): vertices must be a ccGenericPointCloud")
            self._vertices = vertices
            self._triangles: list[tuple[int, int, int]] = []

        def addTriangle(self, i1: int, i2: int, i3: int) -> None:
            n = self._vertices.size()
            if not all(0 <= i < n for i in (i1, i2, i3)):
                raise IndexError(f"triangle ({i1}, {i2}, {i3}) outside 0..{n - 1}")
            self._triangles.append((int(i1), int(i2), int(i3)))

        def size(self) -> int:
            return len(self._triangles)

        def getAssociatedCloud(self) -> ccGenericPointCloud:
            return self._vertices

        def refreshBB(self) -> None:
            pass

    # ---------------------------------------------------------------- feedback
    class ccLog:
        @staticmethod
        def Print(message: str) -> bool:
            log.append(("Print", str(message)))
            return True

        @staticmethod
        def Warning(message: str) -> bool:
            log.append(("Warning", str(message)))
            return True

        @staticmethod
        def Error(message: str) -> bool:
            log.append(("Error", str(message)))
            return True

    class ccProgressDialog:
        #: test hook: isCancelRequested() turns True after this many update() calls
        _cancel_after: int | None = None
        _instances: list[ccProgressDialog] = []  # noqa: RUF012 - test record

        def __init__(self, cancelButton: bool = False) -> None:
            self._cancel_button = cancelButton
            self._updates: list[float] = []
            self._infos: list[str] = []
            self._title = ""
            self._started = False
            self._stopped = False
            ccProgressDialog._instances.append(self)

        def start(self) -> None:
            self._started = True

        def stop(self) -> None:
            self._stopped = True

        def update(self, arg0: float) -> None:
            self._updates.append(float(arg0))

        def setInfo(self, infoStr: str) -> None:
            self._infos.append(str(infoStr))

        def setMethodTitle(self, methodTitle: str) -> None:
            self._title = str(methodTitle)

        def isCancelRequested(self) -> bool:
            n = ccProgressDialog._cancel_after
            return n is not None and len(self._updates) >= n

    # ---------------------------------------------------------------- plugins
    class PythonPluginInterface:
        def __init__(self) -> None:
            pass

        def getActions(self) -> list[Any]:
            return []

        def getIcon(self) -> Any:
            return None

    class Action:
        def __init__(self, name: str, target: Callable[[], Any], icon: Any = None) -> None:
            if not callable(target):
                raise TypeError("Action target must be callable")
            self._name = str(name)
            self._target = target
            self._icon = icon

    # ---------------------------------------------------------------- application
    class ccPythonInstance:
        def __init__(self) -> None:
            self._db = ccHObject("DB root")
            self._selected: list[ccHObject] = []
            self._redraws = 0
            self._ui_updates = 0
            self._added: list[ccHObject] = []
            self._removed: list[ccHObject] = []

        def getSelectedEntities(self) -> list[Any]:
            return list(self._selected)

        def haveSelection(self) -> bool:
            return bool(self._selected)

        def haveOneSelection(self) -> bool:
            return len(self._selected) == 1

        def dbRootObject(self) -> ccHObject:
            return self._db

        def addToDB(self, obj: Any, updateZoom: bool = False, autoExpandDBTree: bool = True,
                    checkDimensions: bool = False, autoRedraw: bool = True) -> None:
            if obj.getParent() is None:
                self._db.addChild(obj)
            self._added.append(obj)

        def removeFromDB(self, entity: Any) -> None:
            parent = entity.getParent()
            if parent is not None:
                parent.detachChild(entity)
            self._removed.append(entity)

        def setSelectedInDB(self, obj: ccHObject, selected: bool) -> None:
            if selected and obj not in self._selected:
                self._selected.append(obj)
            elif not selected and obj in self._selected:
                self._selected.remove(obj)

        def redrawAll(self, only2D: bool = False) -> None:
            self._redraws += 1

        def refreshAll(self, only2D: bool = False) -> None:
            self._redraws += 1

        def updateUI(self) -> None:
            self._ui_updates += 1

        def freezeUI(self, state: bool) -> None:
            pass

    class CLEntityDesc:
        def __init__(self, entity: ccHObject, filename: str, indexInFile: int = -1) -> None:
            p = Path(filename)
            self._entity = entity
            self._basename = p.stem  # QFileInfo::completeBaseName for a one-suffix name
            self._path = str(p.parent)
            self._index = indexInFile

        basename = property(lambda s: s._basename)
        path = property(lambda s: s._path)
        indexInFile = property(lambda s: s._index)

        def getEntity(self) -> ccHObject:
            return self._entity

    class CLCloudDesc(CLEntityDesc):
        pc = property(lambda s: s._entity)

    class ccCommandLineInterface:
        def __init__(self) -> None:
            self._clouds: list[CLCloudDesc] = []
            self._exported: list[tuple[CLCloudDesc, str, str]] = []
            self._export_ext = "bin"

        def clouds(self) -> list[CLCloudDesc]:
            return list(self._clouds)

        def meshes(self) -> list[Any]:
            return []

        def getExportFilename(self, entityDesc: CLEntityDesc, extension: str = "",
                              suffix: str = "", baseOutputFilename: str | None = None,
                              forceNoTimestamp: bool = False) -> str:
            base = entityDesc.basename + (f"_{suffix}" if suffix else "")
            if baseOutputFilename:
                base = baseOutputFilename
            return str(Path(entityDesc.path) / f"{base}.{extension or self._export_ext}")

        def exportEntity(self, entityDesc: CLEntityDesc, suffix: str = "",
                         outputFilename: str | None = None, options: Any = 0) -> str:
            # The real build (pycc-api.txt, checked 2026-12-14) rejects every argument
            # list, the CLCloudDesc from clouds() included; so does the stand-in.
            raise TypeError(
                "exportEntity(): incompatible function arguments. The following argument "
                "types are supported:\n    1. (self: pycc_runtime.ccCommandLineInterface, "
                "entityDesc: pycc_runtime.CLEntityDesc, suffix: QString = '', "
                "outputFilename: QString = None, options: QFlags<...> = 0) -> QString")

        def saveCloud(self, suffix: str = "", allAtOnce: bool = False,
                      allAtOnceFileName: str | None = None) -> bool:
            # as observed: every loaded cloud, <name>_<suffix>_<timestamp>.bin in the
            # working folder; a CLCloudDesc as first argument is a type error
            _typed("saveCloud", (suffix, str), (allAtOnce, bool),
                   (allAtOnceFileName, (str, type(None))))
            for desc in self._clouds:
                name = f"{desc.pc.getName()}_{suffix}_2026-12-14_10h00_00_000.bin"
                _write_entity(desc.pc, Path.cwd() / name)
                self._exported.append((desc, suffix, name))
            return True

    class FileIOFilter:
        class LoadParameters:
            pass

        class SaveParameters:
            pass

        @staticmethod
        def SaveToFile(entities: Any, filename: str, parameters: Any,
                       fileFileter: str = "") -> None:
            _typed("SaveToFile", (entities, ccHObject), (filename, str),
                   (parameters, FileIOFilter.SaveParameters), (fileFileter, str))
            path = Path(filename)
            if fileFileter not in ("", "CloudCompare entities (*.bin)"):
                ccLog.Error(f"[I/O] No filter for '{fileFileter}'")
                return
            if not path.parent.is_dir():
                # CloudCompare reports a failed save in the Console; the binding
                # returns nothing either way
                ccLog.Error(f"[I/O] An error occurred while saving '{path.name}'")
                return
            _write_entity(entities, path)

    gui = ccPythonInstance() if mode == "gui" else None
    cmd = ccCommandLineInterface()

    def GetInstance() -> Any:
        return gui if gui is not None else cmd

    def GetGUIInstance() -> Any:
        return gui

    def GetCmdLineInstance() -> ccCommandLineInterface:
        return cmd

    def ProcessEvents() -> None:
        pass

    for name, obj in list(locals().items()):
        if name in ("mod", "log", "uid", "gui", "cmd", "sf_api", "mode", "name", "obj",
                    "_typed", "_write_entity"):
            continue
        setattr(mod, name, obj)
    mod.PointCoordinateType = np.dtype("float32")
    mod.ScalarType = np.dtype("float64")
    mod.DP_PARENT_OF_OTHER = DEPENDENCY_FLAGS.DP_PARENT_OF_OTHER
    mod._log = log
    mod._saved = []
    mod._sf_api = sf_api
    mod._mode = mode
    return mod


# ------------------------------------------------------------------------ test helpers
def make_cloud(pycc: types.ModuleType, local_xyz: np.ndarray, /, *, name: str = "scan",
               shift: tuple[float, float, float] = (0.0, 0.0, 0.0),
               scanner_local: tuple[float, float, float] | None = None,
               intensity: np.ndarray | None = None) -> Any:
    """A fake ``ccPointCloud`` holding ``local_xyz`` (float32), with an optional sensor.

    ``shift`` is CloudCompare's global shift (local = global + shift); ``scanner_local``
    adds a ``ccGBLSensor`` child whose rigid transformation has that translation.
    """
    xyz = np.asarray(local_xyz, dtype=np.float32)
    cloud = pycc.ccPointCloud(xyz[:, 0], xyz[:, 1], xyz[:, 2])
    cloud.setName(name)
    cloud.setGlobalShift(*shift)
    if intensity is not None:
        cloud.addScalarField("Intensity", np.asarray(intensity, dtype=np.float64))
    if scanner_local is not None:
        sensor = pycc.ccGBLSensor()
        mat = pycc.ccGLMatrix()
        mat.setTranslation(pycc.CCVector3(*scanner_local))
        sensor.setRigidTransformation(mat)
        cloud.addChild(sensor)
    return cloud


def load_as_from_file(pycc: types.ModuleType, cloud: Any, path: Path, /) -> Any:
    """Put ``cloud`` in the DB tree as CloudCompare does for a file it opened: under a
    group named ``"<file name> (<absolute folder>)"`` (``FileIOFilter::LoadFromFile``)."""
    group = pycc.ccHObject(f"{path.name} ({path.resolve().parent})")
    group.addChild(cloud)
    app = pycc.GetInstance()
    if hasattr(app, "addToDB"):
        app.addToDB(group)
    return group


def read_field(cloud: Any, name: str, /) -> np.ndarray:
    """The values of scalar field ``name`` as float64 (test helper, any ``sf_api``)."""
    idx = cloud.getScalarFieldIndexByName(name)
    if idx < 0:
        raise KeyError(name)
    return cloud.getScalarField(idx)._values.astype(np.float64)


def snapshot(cloud: Any, /) -> tuple[Any, ...]:
    """Everything a run may change on a cloud, for 'unchanged' assertions."""
    sfs = tuple((sf.getName(), sf._values.tobytes()) for sf in cloud._sfs)
    kids = tuple((type(c).__name__, c.getName(), c.getChildCountRecursive())
                 for c in cloud._children)
    return (sfs, kids, cloud._displayed_sf, cloud.sfShown(), cloud._xyz.tobytes())
