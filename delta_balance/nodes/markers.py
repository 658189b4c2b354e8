"""
Scene parts (:mod:`delta_balance.sim.scene`) as a visualization_msgs/MarkerArray.

One marker per part, its namespace the part's name, id 0, in one frame (delta_base): RViz 2
and Foxglove draw it with no TF.  Markers never expire: the next array replaces them.
"""

from delta_balance import protocol
from delta_balance.sim import scene
from geometry_msgs.msg import Point, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

MARKER_TYPES = {scene.LINES: Marker.LINE_LIST, scene.STRIP: Marker.LINE_STRIP,
                scene.SPHERE: Marker.SPHERE, scene.DISC: Marker.CYLINDER,
                scene.ARROW: Marker.ARROW, scene.TEXT: Marker.TEXT_VIEW_FACING}
PLACED = (scene.SPHERE, scene.DISC, scene.TEXT)  # drawn at their pose, not through points


def marker_array(parts, stamp, frame_id=protocol.BASE_FRAME):
    """Return the markers of ``parts``, stamped ``stamp`` (a Time), in ``frame_id``."""
    markers = []
    for part in parts:
        # spheres but one: a list of them, drawn through its points
        listed = part.shape == scene.SPHERE and len(part.points) != 1
        marker = Marker(ns=part.name, id=0, action=Marker.ADD,
                        type=Marker.SPHERE_LIST if listed else MARKER_TYPES[part.shape],
                        scale=Vector3(x=float(part.scale[0]), y=float(part.scale[1]),
                                      z=float(part.scale[2])),
                        color=ColorRGBA(r=part.colour[0], g=part.colour[1], b=part.colour[2],
                                        a=part.colour[3]),
                        text=part.text)
        marker.header.stamp, marker.header.frame_id = stamp, frame_id
        marker.pose.orientation.w = 1.0
        if part.shape in PLACED and not listed:
            position = marker.pose.position
            position.x, position.y, position.z = part.points[0].tolist()
        else:
            marker.points = [Point(x=x, y=y, z=z) for x, y, z in part.points.tolist()]
        markers.append(marker)
    return MarkerArray(markers=markers)
