# Writes a flight tape with mcap_ros2.writer (schemas registered from .msg text as ROS 2 ships
# them, comments and all; no QoS metadata) and prints, as JSON, the flattened values written.
# Usage: write_ros2.py OUT.mcap N_INS_EPOCHS
import sys, json, struct, math
from mcap_ros2.writer import Writer
SEP = "=" * 80
HEADER = "# Standard metadata for higher-level stamped data types.\nbuiltin_interfaces/Time stamp\n\n# Transform frame with which this data is associated.\nstring frame_id\n"
TIME = "# Time indicates a specific point in time, relative to a clock's 0 point.\nint32 sec\n\n# The nanoseconds component, valid in the range [0, 1e9).\nuint32 nanosec\n"
VEC3 = "# This represents a vector in free space.\nfloat64 x\nfloat64 y\nfloat64 z\n"
QUAT = "# This represents an orientation in free space in quaternion form.\n\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
def full(main, nested):
    return main + "".join(f"{SEP}\nMSG: {n}\n{t}" for n, t in nested)
IMU = full("# This is a message to hold data from an IMU (Inertial Measurement Unit)\n\nstd_msgs/Header header\n\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance # Row major about x, y, z axes\n\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance # Row major about x, y, z axes\n\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance # Row major x, y z\n",
    [("geometry_msgs/Vector3", VEC3), ("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME), ("geometry_msgs/Quaternion", QUAT)])
STATUS = "# Navigation Satellite fix status for any Global Navigation Satellite System.\n\nint8 STATUS_NO_FIX =  -1        # unable to fix position\nint8 STATUS_FIX =      0        # unaugmented fix\nint8 STATUS_SBAS_FIX = 1        # with satellite-based augmentation\nint8 STATUS_GBAS_FIX = 2        # with ground-based augmentation\n\nint8 status\n\nuint16 SERVICE_GPS =     1\nuint16 SERVICE_GLONASS = 2\nuint16 SERVICE_COMPASS = 4      # includes BeiDou.\nuint16 SERVICE_GALILEO = 8\n\nuint16 service\n"
FIX = full("# Navigation Satellite fix for any Global Navigation Satellite System\n\nstd_msgs/Header header\n\n# Satellite fix status information.\nNavSatStatus status\n\n# Latitude [degrees]. Positive is north of equator; negative is south.\nfloat64 latitude\n\n# Longitude [degrees]. Positive is east of prime meridian; negative is west.\nfloat64 longitude\n\n# Altitude [m]. Positive is above the WGS 84 ellipsoid\nfloat64 altitude\n\nfloat64[9] position_covariance\n\nuint8 COVARIANCE_TYPE_UNKNOWN = 0\nuint8 COVARIANCE_TYPE_APPROXIMATED = 1\nuint8 COVARIANCE_TYPE_DIAGONAL_KNOWN = 2\nuint8 COVARIANCE_TYPE_KNOWN = 3\n\nuint8 position_covariance_type\n",
    [("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME), ("sensor_msgs/NavSatStatus", STATUS)])
TWIST = full("# A twist with reference coordinate frame and timestamp\n\nstd_msgs/Header header\nTwist twist\n",
    [("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME), ("geometry_msgs/Twist", "# This expresses velocity in free space broken into its linear and angular parts.\n\nVector3  linear\nVector3  angular\n"), ("geometry_msgs/Vector3", VEC3)])
IMAGE = full("# This message contains an uncompressed image\n\nstd_msgs/Header header # Header timestamp should be acquisition time of image\n\nuint32 height                # image height, that is, number of rows\nuint32 width                 # image width, that is, number of columns\n\nstring encoding       # Encoding of pixels -- channel meaning, ordering, size\n\nuint8 is_bigendian    # is this data bigendian?\nuint32 step           # Full row length in bytes\nuint8[] data          # actual matrix data, size is (step * rows)\n",
    [("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME)])

out, n = sys.argv[1], int(sys.argv[2])
T0 = 1_700_000_000
expected = []
def hdr(k, hz, frame, off=0):
    ns = k * 1_000_000_000 // hz + off
    return {"stamp": {"sec": T0 + ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": frame}
def flat_h(h):
    return [h["stamp"]["sec"], h["stamp"]["nanosec"], h["frame_id"]]
with open(out, "wb") as f:
    w = Writer(f)
    s_imu = w.register_msgdef("sensor_msgs/msg/Imu", IMU)
    s_fix = w.register_msgdef("sensor_msgs/msg/NavSatFix", FIX)
    s_tw = w.register_msgdef("geometry_msgs/msg/TwistStamped", TWIST)
    s_img = w.register_msgdef("sensor_msgs/msg/Image", IMAGE)
    w.add_metadata("dovetail.scanner", {"pixels": "8", "ifov_rad": "0.004", "boresight_roll_rad": "0", "boresight_pitch_rad": "0", "boresight_yaw_rad": "0.01", "lever_arm_m": "0.5,0,-0.3", "saturation_dn": "65000"})
    w.add_metadata("dovetail.gnss", {"lever_arm_m": "0,0,1.5", "sigma_horizontal_m": "0.05", "sigma_vertical_m": "0.1"})
    w.add_metadata("dovetail.mission", {"name": "python", "terrain_height_m": "87.5"})
    for k in range(n):
        h = hdr(k, 50, "imu")
        log = (T0 * 10**9) + k * 20_000_000
        a = 0.001 * k
        q = {"x": 0.0, "y": 0.0, "z": math.sin(a / 2), "w": math.cos(a / 2)}
        cov = [-1.0] + [0.0] * 8
        av = {"x": 1e-3 * math.cos(k), "y": -2e-4 * k, "z": 1.0 / 3.0}
        la = {"x": 0.1 * k, "y": -0.2, "z": 9.80665}
        w.write_message("/ins/imu", s_imu, {"header": h, "orientation": q, "orientation_covariance": cov, "angular_velocity": av, "angular_velocity_covariance": cov, "linear_acceleration": la, "linear_acceleration_covariance": cov}, log_time=log)
        expected.append(["/ins/imu"] + flat_h(h) + [q["x"], q["y"], q["z"], q["w"]] + cov + [av["x"], av["y"], av["z"]] + cov + [la["x"], la["y"], la["z"]] + cov)
        fix = {"header": h, "status": {"status": 0, "service": 1}, "latitude": 48.0 + 1e-6 * k, "longitude": -122.0 - 1e-6 * k, "altitude": 100.0 + k / 7.0, "position_covariance": [0.0] * 9, "position_covariance_type": 0}
        w.write_message("/ins/fix", s_fix, fix, log_time=log)
        expected.append(["/ins/fix"] + flat_h(h) + [0, 1, fix["latitude"], fix["longitude"], fix["altitude"]] + [0.0] * 9 + [0])
        tw = {"header": h, "twist": {"linear": {"x": 50.0, "y": -1.5 + k / 1000.0, "z": 0.25}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}}
        w.write_message("/ins/velocity", s_tw, tw, log_time=log)
        expected.append(["/ins/velocity"] + flat_h(h) + [50.0, -1.5 + k / 1000.0, 0.25, 0.0, 0.0, 0.0])
        if k % 50 == 10:
            g = k // 50
            status = -1 if g == 2 else 2
            gh = hdr(k, 50, "gnss", 5_000_000)
            gcov = [0.0025, 0, 0, 0, 0.0025, 0, 0, 0, 0.01]
            gf = {"header": gh, "status": {"status": status, "service": 1}, "latitude": 48.0 + 1e-6 * k + 1e-9, "longitude": -122.0, "altitude": 101.5, "position_covariance": gcov, "position_covariance_type": 2}
            w.write_message("/gnss/fix", s_fix, gf, log_time=log + 5_000_000)
            expected.append(["/gnss/fix"] + flat_h(gh) + [status, 1, gf["latitude"], gf["longitude"], gf["altitude"]] + [float(c) for c in gcov] + [2])
        if k % 5 != 4:
            lh = hdr(k, 50, "scanner", 1_000_000)
            px = [(k * 131 + i * 977) % 65535 + 1 for i in range(8)]
            img = {"header": lh, "height": 1, "width": 8, "encoding": "mono16", "is_bigendian": 0, "step": 16, "data": struct.pack("<8H", *px)}
            w.write_message("/scanner/line", s_img, img, log_time=log + 1_000_000)
            expected.append(["/scanner/line"] + flat_h(lh) + px)
    w.finish()
print(json.dumps(expected))
