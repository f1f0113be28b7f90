"""A stand-in for Meshcat in the scene tests (imported by test modules; pytest puts tests/ on
sys.path): it keeps the objects and the latest transform and property of each path."""

import numpy as np


class RecordingMeshcat:
    """Keeps the objects and the latest transform and property of each path, and the camera."""

    def __init__(self):
        self.objects, self.transforms, self.properties = set(), {}, {}

    def Delete(self, path):
        self.objects = {p for p in self.objects if not p.startswith(path)}

    def SetObject(self, path, *args, **kwargs):
        self.objects.add(path)

    SetLine = SetTriangleMesh = SetObject

    def SetTransform(self, path, X, time_in_recording=None):
        self.transforms[path] = X

    def SetProperty(self, path, name, value, time_in_recording=None):
        self.properties[(path, name)] = value

    def SetCameraPose(self, camera, target):
        self.camera = (np.asarray(camera), np.asarray(target))
