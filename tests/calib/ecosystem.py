# ruff: noqa: E501, W291, W293  (the tools' files have long lines and trailing blanks; kept verbatim)
"""Calibration files in the exact layouts of the tools that write them, with their published numbers.

- VINS-Fusion ``config/euroc/cam0_mei.yaml``, ``cam0_pinhole.yaml`` and ``config/tumvi/cam0_tumvi.yaml``
  (CamOdoCal's MEI, PINHOLE and KANNALA_BRANDT);
- ORB-SLAM3 ``Examples/Monocular/EuRoC.yaml`` (``Camera.`` keys, no image size) and ``TUM-VI.yaml``
  (``File.version: "1.0"``, ``Camera1.`` keys, ``Camera.width``);
- OpenVINS ``config/euroc_mav/kalibr_imucam_chain.yaml`` (``%YAML:1.0``, ``T_imu_cam``);
- OpenCV ``samples/cpp/tutorial_code/calib3d/camera_calibration/out_camera_data.yml`` (``Camera_Matrix``,
  ``image_Width``; three-digit exponents) and the same camera as FileStorage XML;
- a ROS ``camera_info`` YAML as ``camera_calibration_parsers`` writes it (EuRoC cam0's radtan numbers,
  TUM-VI's equidistant ones, and a rational_polynomial camera);
- a Kalibr ``omni-radtan`` camchain (the EuRoC MEI numbers above, in Kalibr's intrinsics order);
- COLMAP cameras.txt lines of the fisheye models and FULL_OPENCV with rational terms.
"""

from __future__ import annotations

VINS_MEI = """\
%YAML:1.0
---
model_type: MEI
camera_name: camera
image_width: 752
image_height: 480
mirror_parameters:
   xi: 3.6313355285286337e+00
distortion_parameters:
   k1: 1.1757726639872075e+00
   k2: 1.5491281051140213e+01
   p1: -8.1237172954550494e-04
   p2: 6.7297684030310243e-04
projection_parameters:
   gamma1: 2.1387619122017772e+03
   gamma2: 2.1315886210259278e+03
   u0: 3.6119856633263799e+02
   v0: 2.4827644773395667e+02
"""
VINS_MEI_PARAMS = dict(fx=2.1387619122017772e+03, fy=2.1315886210259278e+03, cx=3.6119856633263799e+02,
                       cy=2.4827644773395667e+02, xi=3.6313355285286337e+00, k1=1.1757726639872075e+00,
                       k2=1.5491281051140213e+01, p1=-8.1237172954550494e-04, p2=6.7297684030310243e-04)

VINS_PINHOLE = """\
%YAML:1.0
---
model_type: PINHOLE
camera_name: camera
image_width: 752
image_height: 480
distortion_parameters:
   k1: -2.9250563288482467e-01
   k2: 8.3305380138632271e-02
   p1: 2.4650824570721693e-05
   p2: -1.1770093773613896e-04
projection_parameters:
   fx: 4.6170381623421628e+02
   fy: 4.6043378588777085e+02
   cx: 3.6322379726457223e+02
   cy: 2.4818637846327383e+02
"""
VINS_PINHOLE_PARAMS = dict(fx=4.6170381623421628e+02, fy=4.6043378588777085e+02, cx=3.6322379726457223e+02,
                           cy=2.4818637846327383e+02, k1=-2.9250563288482467e-01, k2=8.3305380138632271e-02,
                           p1=2.4650824570721693e-05, p2=-1.1770093773613896e-04, k3=0.0)

VINS_KB = """\
%YAML:1.0
---
model_type: KANNALA_BRANDT
camera_name: tumvi_cam0
image_width: 512
image_height: 512
projection_parameters:
   k2: 0.0034823894
   k3: 0.000715034845
   k4: -0.00205323614
   k5: 0.000202936736
   mu: 190.97847715128717
   mv: 190.9733070521226
   u0: 254.93170605935475
   v0: 256.8974428996504
"""
VINS_KB_PARAMS = dict(fx=190.97847715128717, fy=190.9733070521226, cx=254.93170605935475, cy=256.8974428996504,
                      k1=0.0034823894, k2=0.000715034845, k3=-0.00205323614, k4=0.000202936736)

ORB_EUROC = """\
%YAML:1.0

#--------------------------------------------------------------------------------------------
# Camera Parameters. Adjust them!
#--------------------------------------------------------------------------------------------
Camera.type: "PinHole"

# Camera calibration and distortion parameters (OpenCV) 
Camera.fx: 458.654
Camera.fy: 457.296
Camera.cx: 367.215
Camera.cy: 248.375

Camera.k1: -0.28340811
Camera.k2: 0.07395907
Camera.p1: 0.00019359
Camera.p2: 1.76187114e-05

# Camera frames per second 
Camera.fps: 20.0

# Color order of the images (0: BGR, 1: RGB. It is ignored if images are grayscale)
Camera.RGB: 1

#--------------------------------------------------------------------------------------------
# ORB Parameters
#--------------------------------------------------------------------------------------------

# ORB Extractor: Number of features per image
ORBextractor.nFeatures: 1000

# ORB Extractor: Scale factor between levels in the scale pyramid 	
ORBextractor.scaleFactor: 1.2

# ORB Extractor: Number of levels in the scale pyramid	
ORBextractor.nLevels: 8

ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7

#--------------------------------------------------------------------------------------------
# Viewer Parameters
#---------------------------------------------------------------------------------------------
Viewer.KeyFrameSize: 0.05
Viewer.KeyFrameLineWidth: 1
Viewer.GraphLineWidth: 0.9
Viewer.PointSize: 2
Viewer.CameraSize: 0.08
Viewer.CameraLineWidth: 3
Viewer.ViewpointX: 0
Viewer.ViewpointY: -0.7
Viewer.ViewpointZ: -1.8
Viewer.ViewpointF: 500

"""
ORB_EUROC_PARAMS = dict(fx=458.654, fy=457.296, cx=367.215, cy=248.375, k1=-0.28340811, k2=0.07395907,
                        p1=0.00019359, p2=1.76187114e-05, k3=0.0)

ORB_TUMVI = """\
%YAML:1.0

#--------------------------------------------------------------------------------------------
# Camera Parameters. Adjust them!
#--------------------------------------------------------------------------------------------
File.version: "1.0"

Camera.type: "KannalaBrandt8"

# Camera calibration and distortion parameters (OpenCV) 
Camera1.fx: 190.978477
Camera1.fy: 190.973307
Camera1.cx: 254.931706
Camera1.cy: 256.897442

# Equidistant distortion 0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202, 0.00020293673591811182
Camera1.k1: 0.003482389402
Camera1.k2: 0.000715034845
Camera1.k3: -0.002053236141
Camera1.k4: 0.000202936736
    
# Camera resolution
Camera.width: 512
Camera.height: 512

# Camera frames per second 
Camera.fps: 20

# Color order of the images (0: BGR, 1: RGB. It is ignored if images are grayscale)
Camera.RGB: 1

#--------------------------------------------------------------------------------------------
# ORB Parameters
#--------------------------------------------------------------------------------------------

# ORB Extractor: Number of features per image
ORBextractor.nFeatures: 1500 # Tested with 1250

ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7
"""
ORB_TUMVI_PARAMS = dict(fx=190.978477, fy=190.973307, cx=254.931706, cy=256.897442, k1=0.003482389402,
                        k2=0.000715034845, k3=-0.002053236141, k4=0.000202936736)

OPENVINS_EUROC = """\
%YAML:1.0

cam0:
  T_imu_cam: #rotation from camera to IMU R_CtoI, position of camera in IMU p_CinI
    - [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975]
    - [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768]
    - [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949]
    - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [1]
  camera_model: pinhole
  distortion_coeffs: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
  distortion_model: radtan
  intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv
  resolution: [752, 480]
  rostopic: /cam0/image_raw
cam1:
  T_imu_cam: #rotation from camera to IMU R_CtoI, position of camera in IMU p_CinI
    - [0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556]
    - [0.999598781151, 0.0130119051815, 0.0251588363115, 0.0453689425024]
    - [-0.0253898008918, 0.0179005838253, 0.999517347078, 0.00786212447038]
    - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [0]
  camera_model: pinhole
  distortion_coeffs: [-0.28368365,0.07451284,-0.00010473,-3.55590700e-05]
  distortion_model: radtan
  intrinsics: [457.587, 456.134, 379.999, 255.238] #fu, fv, cu, cv
  resolution: [752, 480]
  rostopic: /cam1/image_raw"""

OPENCV_SAMPLE_YML = """\
%YAML:1.0
calibration_Time: "08/19/11 20:44:38"
nrOfFrames: 8
image_Width: 640
image_Height: 480
board_Width: 9
board_Height: 6
square_Size: 50.
FixAspectRatio: 1.
# flags:  +fix_aspectRatio +fix_principal_point +zero_tangent_dist
flagValue: 14
Camera_Matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 6.5746697810243404e+002, 0., 3.1950000000000000e+002, 0.,
       6.5746697810243404e+002, 2.3950000000000000e+002, 0., 0., 1. ]
Distortion_Coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -4.1802327018241026e-001, 5.0715243805833121e-001, 0., 0.,
       -5.7843596847939704e-001 ]
Avg_Reprojection_Error: 3.8441346462381665e-001
Per_View_Reprojection_Errors: !!opencv-matrix
   rows: 8
   cols: 1
   dt: f
   data: [ 5.04357755e-001, 4.85754758e-001, 3.99563968e-001,
       4.13829178e-001, 3.53570908e-001, 3.21116358e-001,
       2.74473161e-001, 2.39761785e-001 ]
"""
OPENCV_SAMPLE_PARAMS = dict(fx=6.5746697810243404e+002, fy=6.5746697810243404e+002, cx=3.1950000000000000e+002,
                            cy=2.3950000000000000e+002, k1=-4.1802327018241026e-001, k2=5.0715243805833121e-001,
                            p1=0.0, p2=0.0, k3=-5.7843596847939704e-001)

OPENCV_SAMPLE_XML = """\
<?xml version="1.0"?>
<opencv_storage>
<calibration_Time>"08/19/11 20:44:38"</calibration_Time>
<nrOfFrames>8</nrOfFrames>
<image_Width>640</image_Width>
<image_Height>480</image_Height>
<board_Width>9</board_Width>
<board_Height>6</board_Height>
<square_Size>50.</square_Size>
<FixAspectRatio>1.</FixAspectRatio>
<flagValue>14</flagValue>
<Camera_Matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    6.5746697810243404e+002 0. 3.1950000000000000e+002 0.
    6.5746697810243404e+002 2.3950000000000000e+002 0. 0. 1.</data></Camera_Matrix>
<Distortion_Coefficients type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -4.1802327018241026e-001 5.0715243805833121e-001 0. 0.
    -5.7843596847939704e-001</data></Distortion_Coefficients>
<Avg_Reprojection_Error>3.8441346462381665e-001</Avg_Reprojection_Error>
</opencv_storage>
"""

ROS_PLUMB_BOB = """\
image_width: 752
image_height: 480
camera_name: cam0
camera_matrix:
  rows: 3
  cols: 3
  data: [458.654, 0, 367.215, 0, 457.296, 248.375, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [458.654, 0, 367.215, 0, 0, 457.296, 248.375, 0, 0, 0, 1, 0]
"""

ROS_EQUIDISTANT = """\
image_width: 512
image_height: 512
camera_name: tumvi_cam0
camera_matrix:
  rows: 3
  cols: 3
  data: [190.97847715128717, 0, 254.93170605935475, 0, 190.9733070521226, 256.8974428996504, 0, 0, 1]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202, 0.00020293673591811182]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [190.97847715128717, 0, 254.93170605935475, 0, 0, 190.9733070521226, 256.8974428996504, 0, 0, 0, 1, 0]
"""

#: a rational_polynomial camera (coefficients of the magnitude a depth camera's factory calibration holds)
ROS_RATIONAL_D = [0.5248, -2.7103, 0.0003, -0.0001, 1.6136, 0.4046, -2.5275, 1.5335]
ROS_RATIONAL = f"""\
image_width: 640
image_height: 576
camera_name: depth
camera_matrix:
  rows: 3
  cols: 3
  data: [504.2, 0, 321.8, 0, 504.3, 329.1, 0, 0, 1]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [{", ".join(map(str, ROS_RATIONAL_D))}]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [504.2, 0, 321.8, 0, 0, 504.3, 329.1, 0, 0, 0, 1, 0]
"""

KALIBR_OMNI_RADTAN = """\
cam0:
  cam_overlaps: []
  camera_model: omni
  distortion_coeffs: [1.1757726639872075, 15.491281051140213, -0.00081237172954550494, 0.00067297684030310243]
  distortion_model: radtan
  intrinsics: [3.6313355285286337, 2138.7619122017772, 2131.5886210259278, 361.19856633263799, 248.27644773395667]
  resolution: [752, 480]
  rostopic: /cam0/image_raw
"""

COLMAP_FISHEYE = """\
# Camera list with one line of data per camera:
#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]
# Number of cameras: 4
1 RADIAL_FISHEYE 512 512 190.97 255.43 257.39 0.0034823894 0.000715034845
2 SIMPLE_RADIAL_FISHEYE 512 512 190.97 255.43 257.39 0.0034823894
3 THIN_PRISM_FISHEYE 512 512 190.97847715128717 190.9733070521226 255.43170605935475 257.3974428996504 0.0034823894 0.000715034845 0 0 -0.00205323614 0.000202936736 0 0
4 FULL_OPENCV 640 576 504.2 504.3 322.3 329.6 0.5248 -2.7103 0.0003 -0.0001 1.6136 0.4046 -2.5275 1.5335
"""
