"""Blackboard keys, named by what they hold. One leaf writes a key; later leaves read it.

A new tree reuses a leaf by passing other keys to its constructor.
"""

QUERY = "/mission/query"  # str: the natural-language query
SCAN_FOLDER = "/mission/scan_folder"  # pathlib.Path of the pre-scan
START_POSE = "/mission/start_pose"  # 4x4: where the robot stood when the mission began
SCAN = "/scan/scan"  # perception.scan.Scan
OBSTACLES = "/scan/obstacles"  # perception.body_planning.ObstacleMap (of the whole scan)

TARGET = "/fetch/target"  # perception.query.QueryMatch: the object's mask, points, centroid
TARGET_LOST = "/fetch/target_lost"  # bool: the object is not where the scan says any more
GRASPS = "/fetch/grasps"  # perception.grasps.Grasps: filtered candidates, best first
BODY_CANDIDATES = "/fetch/body_candidates"  # list[BodyCandidate], best first
PLAN = "/fetch/plan"  # behaviours.fetch_plan.FetchPlan: ranked (body pose, grasp) pairs + used ones
CHOICE = "/fetch/choice"  # behaviours.fetch_plan.Choice: the pair being tried now
BODY_GOAL = "/fetch/body_goal"  # 4x4: where the robot walks next
