"""The approach controller: the last metres to the cone, on the camera (the thesis's ``controle_camera``)."""
