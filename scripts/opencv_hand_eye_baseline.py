#!/usr/bin/env python3
"""OpenCV 4.6 hand-eye baseline on benchvision's rendered hand-eye scenes.

Runs plain OpenCV 4.6 (opencv-contrib-python-headless 4.6.0.66, the venv of
scripts/baseline_tracker.py): ChArUco corners by aruco.interpolateCornersCharuco
with the true intrinsics, board poses by estimatePoseCharucoBoard, then every
calibrateHandEye method, against the truth.json the renderer wrote.

    benchvision render --preset hand-eye --seed 21 --setup eye-to-hand --out scene/
    target/py-baseline/bin/python scripts/opencv_hand_eye_baseline.py scene/ [more scenes]

Prints, per method, the RMS (and max) translation and rotation error of the
camera transform (flange_from_cam or base_from_cam) over the scenes given.
Scenes are expected to share one setup.
"""
import cv2, numpy as np, json, glob, sys, math, csv
def q2m(q):
    x,y,z,w=q
    return np.array([[1-2*(y*y+z*z),2*(x*y-z*w),2*(x*z+y*w)],[2*(x*y+z*w),1-2*(x*x+z*z),2*(y*z-x*w)],[2*(x*z-y*w),2*(y*z+x*w),1-2*(x*x+y*y)]])
def rot_deg(R1,R2):
    c=(np.trace(R1@R2.T)-1)/2; return math.degrees(math.acos(max(-1,min(1,c))))
methods={'Tsai':cv2.CALIB_HAND_EYE_TSAI,'Park':cv2.CALIB_HAND_EYE_PARK,'Horaud':cv2.CALIB_HAND_EYE_HORAUD,'Andreff':cv2.CALIB_HAND_EYE_ANDREFF,'Daniilidis':cv2.CALIB_HAND_EYE_DANIILIDIS}
res={m:[] for m in methods}
for d in sys.argv[1:]:
    fs=cv2.FileStorage(d+'/cam.yaml',cv2.FILE_STORAGE_READ); K=fs.getNode('camera_matrix').mat(); D=fs.getNode('distortion_coefficients').mat()
    t=json.load(open(d+'/truth.json')); eih=t['setup']=='eye-in-hand'
    T=t['flange_from_cam' if eih else 'base_from_cam']; RT=q2m(T['rotation']); tT=np.array(T['translation'])
    dic=cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100); board=cv2.aruco.CharucoBoard_create(9,7,0.03,0.022,dic)
    rows=list(csv.DictReader(open(d+'/robot_poses.csv')))
    Rg=[];tg=[];Rt=[];tt=[]
    for i,r in enumerate(rows):
        im=cv2.imread(d+'/frames/%06d.png'%i,0)
        c,ids,_=cv2.aruco.detectMarkers(im,dic)
        if ids is None: continue
        n,cc,ci=cv2.aruco.interpolateCornersCharuco(c,ids,im,board,cameraMatrix=K,distCoeffs=D)
        if n<6: continue
        ok,rv,tv=cv2.aruco.estimatePoseCharucoBoard(cc,ci,board,K,D,None,None)
        if not ok: continue
        R=q2m([float(r[k]) for k in ('qx','qy','qz','qw')]); p=np.array([float(r[k]) for k in 'xyz'])
        if not eih: R,p=R.T,-R.T@p   # gripper2base := inv(base_from_flange) for eye-to-hand
        Rg.append(R);tg.append(p);Rt.append(cv2.Rodrigues(rv)[0]);tt.append(tv.ravel())
    for m,f in methods.items():
        try:
            R,tv=cv2.calibrateHandEye(Rg,tg,Rt,tt,method=f)
            res[m].append((1e3*np.linalg.norm(tv.ravel()-tT), rot_deg(R,RT)))
        except cv2.error as e:
            res[m].append((float('nan'),float('nan')))
for m,v in res.items():
    a=np.array(v); print('OpenCV 4.6 %-10s RMS %.3f mm %.4f°  max %.3f mm'%(m, math.sqrt(np.nanmean(a[:,0]**2)), math.sqrt(np.nanmean(a[:,1]**2)), np.nanmax(a[:,0])))
