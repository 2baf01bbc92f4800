<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4">
  <TreeNodesModel>
    <Action ID="BlackboardFlagIsFalse">
      <input_port name="flag" type="bool">a flag (e.g. the object is not where the scan says any more); optional: read with a default, needs no writer</input_port>
      <MetadataFields>
        <Metadata description="SUCCESS when the boolean under ``key`` is False or unset, FAILURE when it is True." />
      </MetadataFields>
    </Action>
    <Action ID="Carry">
      <input_port name="choice" type="Choice" default="{fetch/choice}">the (body pose, grasp) pair being tried; optional: read with a default, needs no writer</input_port>
      <input_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid; optional: read with a default, needs no writer</input_port>
      <MetadataFields>
        <Metadata description="Bring the held object back over the body (:func:`over_the_body`; where a board above stops that, from where the hand stopped), stow the arm with it and check it is still held." />
      </MetadataFields>
    </Action>
    <Action ID="ChooseNextPair">
      <input_port name="plan" type="FetchPlan" default="{fetch/plan}">ranked (body pose, grasp) pairs and the ones given up on</input_port>
      <output_port name="choice" type="Choice" default="{fetch/choice}">the (body pose, grasp) pair being tried</output_port>
      <output_port name="goal" type="Pose" default="{fetch/body_goal}">a 4x4 body pose in the map frame</output_port>
      <MetadataFields>
        <Metadata description="Writes the best body pose + grasp not yet given up on; fails when none is left." />
      </MetadataFields>
    </Action>
    <Action ID="CloseDrawer">
      <input_port name="drawer" type="DrawerEstimate" default="{search/drawer}">the drawer being opened</input_port>
      <inout_port name="opening" type="float" default="{search/opening}">how far the drawer is pulled open (m), 0 if closed; optional: read with a default, needs no writer</inout_port>
      <inout_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</inout_port>
      <MetadataFields>
        <Metadata description="Pushes an opened drawer closed with the gripper shut, from the farthest start in front of the handle the arm reaches (:func:`push_start`), and backs the hand off the front before it stows (:func:`back_out`); the obstacle map keeps what is still open (:func:`with_opening`); nothing to do if it is closed." />
      </MetadataFields>
    </Action>
    <Action ID="CorrectDrawers">
      <input_port name="report" type="Relocalisation" default="{run/relocalisation}">the latest re-localisation, applied or not</input_port>
      <inout_port name="drawer" type="DrawerEstimate" default="{search/drawer}">the drawer being opened</inout_port>
      <inout_port name="drawers" type="list[DrawerEstimate]" default="{search/drawers}">drawer estimates</inout_port>
      <inout_port name="stand" type="Pose" default="{search/drawer_stand}">a 4x4 body pose in the map frame</inout_port>
      <MetadataFields>
        <Metadata description="Moves the drawer being opened, every drawer still to open and the drawer stand with the map correction of the re-localisation just before (under ``report_key``); nothing to do when that correction was refused." />
      </MetadataFields>
    </Action>
    <Action ID="DetectDrawers">
      <input_port name="cabinet" type="QueryMatch" default="{search/cabinet}">the cabinet being looked at</input_port>
      <inout_port name="sightings" type="list[DrawerEstimate]" default="{search/sightings}">drawer estimates; optional: read with a default, needs no writer</inout_port>
      <input_port name="kappa" type="float">parameter</input_port>
      <MetadataFields>
        <Metadata description="Points the hand camera at the cabinet, captures a burst of frames (averaged), detects drawers and handles, matches them (Hungarian on IoA) and adds each matched drawer's 3D estimate to the sightings." />
      </MetadataFields>
    </Action>
    <Action ID="DrawerFitsObject">
      <input_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid</input_port>
      <input_port name="drawer" type="DrawerEstimate" default="{search/drawer}">the drawer being opened</input_port>
      <input_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</input_port>
      <input_port name="opening" type="float" default="0.3">parameter</input_port>
      <MetadataFields>
        <Metadata description="Succeeds when the object (its points in the scan) fits into the drawer pulled out ``opening`` metres (:func:`fits`); fails saying which of its sizes does not, so a tree goes on to the next drawer." />
      </MetadataFields>
    </Action>
    <Action ID="EstimateGrasps">
      <input_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid</input_port>
      <input_port name="scan" type="Scan" default="{scan/scan}">the pre-scan (perception.scan.Scan)</input_port>
      <output_port name="grasps" type="Grasps" default="{fetch/grasps}">grasp candidates, best first</output_port>
      <MetadataFields>
        <Metadata description="Runs the configured grasp estimator (``perception.get(&quot;grasp_estimator&quot;)``) on the object." />
      </MetadataFields>
    </Action>
    <Decorator ID="ForEach">
      <input_port name="source" type="list[any]">the items to loop over</input_port>
      <output_port name="target" type="any">the item of this round</output_port>
      <MetadataFields>
        <Metadata description="py_trees' ``ForEach`` (the child once per item of ``source_key``, each written to ``target_key`` first; FAILURE at the first item that fails) with its keys declared as ports." />
      </MetadataFields>
    </Decorator>
    <Decorator ID="ForEachUntilSuccess">
      <input_port name="source" type="list[any]">the items to loop over</input_port>
      <output_port name="item" type="any">the item of this round</output_port>
      <MetadataFields>
        <Metadata description="Runs the child once per item of the list under ``source_key`` (each item written to ``item_key`` first) and succeeds with the first item for which the child succeeds." />
      </MetadataFields>
    </Decorator>
    <Action ID="FuseDrawers">
      <input_port name="sightings" type="list[DrawerEstimate]" default="{search/sightings}">drawer estimates; optional: read with a default, needs no writer</input_port>
      <input_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</input_port>
      <input_port name="cabinets" type="list[QueryMatch]" default="{search/cabinets}">every cabinet found in the scan; optional: read with a default, needs no writer</input_port>
      <inout_port name="drawers" type="list[DrawerEstimate]" default="{search/drawers}">drawer estimates; optional: read with a default, needs no writer</inout_port>
      <inout_port name="log" type="list[str]" default="{search/log}">notes for the result; optional: read with a default, needs no writer</inout_port>
      <input_port name="stand_offs" type="tuple[float, ...]">parameter</input_port>
      <input_port name="pull" type="float">parameter</input_port>
      <input_port name="eps" type="float" default="0.1">parameter</input_port>
      <MetadataFields>
        <Metadata description="Clusters this cabinet's sightings in 3D (DBSCAN on handle positions) into drawers and adds them to the drawers to open (:func:`search_order`), before those of the cabinets looked at earlier (the body stands at this one: the walk back across the room comes once, after its drawers): those that can be a cabinet's first, and of each group those the arm can reach first (a handle near the floor is out of reach of the standing body)." />
      </MetadataFields>
    </Action>
    <Action ID="GiveUpChoice">
      <input_port name="plan" type="FetchPlan" default="{fetch/plan}">ranked (body pose, grasp) pairs and the ones given up on; optional: read with a default, needs no writer</input_port>
      <input_port name="choice" type="Choice" default="{fetch/choice}">the (body pose, grasp) pair being tried; optional: read with a default, needs no writer</input_port>
      <input_port name="scope" type="str">parameter</input_port>
      <MetadataFields>
        <Metadata description="Marks the current choice as failed (its body pose, or just the pair) and fails, so the enclosing retry takes the next one." />
      </MetadataFields>
    </Action>
    <Action ID="GraspObject">
      <input_port name="choice" type="Choice" default="{fetch/choice}">the (body pose, grasp) pair being tried</input_port>
      <input_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid</input_port>
      <input_port name="scan" type="Scan" default="{scan/scan}">the pre-scan (perception.scan.Scan)</input_port>
      <input_port name="plan" type="FetchPlan" default="{fetch/plan}">ranked (body pose, grasp) pairs and the ones given up on</input_port>
      <inout_port name="lost" type="bool" default="{fetch/target_lost}">a flag (e.g. the object is not where the scan says any more); optional: read with a default, needs no writer</inout_port>
      <MetadataFields>
        <Metadata description="Look at the object, shift the chosen grasp by how far off the hand camera sees the scan there, approach straight in along the grasp's axis, close and check the gripper holds the object; then take it out the way the hand came in (straight up for a grasp from above)." />
      </MetadataFields>
    </Action>
    <Action ID="ImpedancePull">
      <input_port name="drawer" type="DrawerEstimate" default="{search/drawer}">the drawer being opened</input_port>
      <output_port name="opening" type="float" default="{search/opening}">how far the drawer is pulled open (m), 0 if closed</output_port>
      <inout_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</inout_port>
      <input_port name="pull" type="float">parameter</input_port>
      <input_port name="openings" type="tuple[float, ...]" default="(0.1, 0.06)">parameter</input_port>
      <MetadataFields>
        <Metadata description="Grasps the handle (in until the fingertips meet the front) and pulls it along the axis with an impedance command that is compliant across the axis; writes how far the drawer opened, and adds what it brought out of the cabinet to the obstacle map (:func:`with_opening`), fails if it did not open." />
      </MetadataFields>
    </Action>
    <Action ID="InspectDrawer">
      <input_port name="query" type="str" default="{mission/query}">the natural-language query</input_port>
      <input_port name="drawer" type="DrawerEstimate" default="{search/drawer}">the drawer being opened</input_port>
      <input_port name="opening" type="float" default="{search/opening}">how far the drawer is pulled open (m), 0 if closed</input_port>
      <output_port name="finding" type="Finding" default="{search/finding}">where the object was seen in a drawer</output_port>
      <inout_port name="inspected" type="int" default="{search/inspected}">a count; optional: read with a default, needs no writer</inout_port>
      <input_port name="threshold" type="float">parameter</input_port>
      <input_port name="views" type="tuple[tuple[float, float], ...]" default="((75.0, 0.4), (68.0, 0.42), (75.0, 0.5))">parameter</input_port>
      <input_port name="second" type="tuple[tuple[float, float], ...]" default="((72.0, 0.45), (70.0, 0.38))">parameter</input_port>
      <MetadataFields>
        <Metadata description="Holds the hand camera over the open drawer (pitched steeply down) and runs the zero-shot detector for the query, from three views (up to five with the second looks below): the majority decides, and its looks must have seen the object in the same place (``agreeing_sightings``) inside the drawer (``inside_drawer``), in a box smaller than most of the picture, so one missed or false detection does not decide the search; two looks that agree end it early." />
      </MetadataFields>
    </Action>
    <Action ID="LoadScan">
      <input_port name="folder" type="Path" default="{mission/scan_folder}">the folder of the pre-scan</input_port>
      <output_port name="scan" type="Scan" default="{scan/scan}">the pre-scan (perception.scan.Scan)</output_port>
      <output_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</output_port>
      <MetadataFields>
        <Metadata description="Reads the scan folder named on the blackboard; fails clearly on a missing or corrupt scan." />
      </MetadataFields>
    </Action>
    <Action ID="LocalizeCabinets">
      <input_port name="scan" type="Scan" default="{scan/scan}">the pre-scan (perception.scan.Scan)</input_port>
      <output_port name="cabinets" type="list[QueryMatch]" default="{search/cabinets}">every cabinet found in the scan</output_port>
      <input_port name="words" type="tuple[str, ...]" default="('cabinet', 'dresser', 'chest of drawers')">parameter</input_port>
      <input_port name="threshold" type="float | None" default="None">parameter</input_port>
      <MetadataFields>
        <Metadata description="Writes every mask similar enough to a word for cabinets; fails when there is none." />
      </MetadataFields>
    </Action>
    <Action ID="LocalizeObject">
      <input_port name="query" type="str" default="{mission/query}">the natural-language query</input_port>
      <input_port name="scan" type="Scan" default="{scan/scan}">the pre-scan (perception.scan.Scan)</input_port>
      <output_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid</output_port>
      <output_port name="lost" type="bool" default="{fetch/target_lost}">a flag (e.g. the object is not where the scan says any more)</output_port>
      <input_port name="threshold" type="float | None">parameter</input_port>
      <MetadataFields>
        <Metadata description="Matches the query against the scan's mask features; writes the object's points and centroid." />
      </MetadataFields>
    </Action>
    <Action ID="LookAtTarget">
      <input_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid</input_port>
      <input_port name="height" type="float" default="0.35">parameter</input_port>
      <MetadataFields>
        <Metadata description="Points the hand camera at the object from where the body stands, records a picture, stows the arm." />
      </MetadataFields>
    </Action>
    <Action ID="Navigate">
      <input_port name="goal" type="Pose" default="{fetch/body_goal}">a 4x4 body pose in the map frame</input_port>
      <inout_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</inout_port>
      <inout_port name="blocked" type="list[BlockedSpot]" default="{run/blocked}">where walks met something; optional: read with a default, needs no writer</inout_port>
      <input_port name="shortcut" type="float" default="0.0">parameter</input_port>
      <MetadataFields>
        <Metadata description="Plans a collision-free path to the pose under ``goal_key`` and walks it." />
      </MetadataFields>
    </Action>
    <Action ID="ObjectInThisDrawer">
      <input_port name="finding" type="Finding" default="{search/finding}">where the object was seen in a drawer; optional: read with a default, needs no writer</input_port>
      <output_port name="found" type="Finding" default="{search/found}">where the object was seen in a drawer</output_port>
      <MetadataFields>
        <Metadata description="SUCCESS (and the finding recorded as the search's result) if inspection saw the object." />
      </MetadataFields>
    </Action>
    <Action ID="ObserveTarget">
      <output_port name="lost" type="bool" default="{fetch/target_lost}">a flag (e.g. the object is not where the scan says any more)</output_port>
      <inout_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid</inout_port>
      <input_port name="radius" type="float" default="0.3">parameter</input_port>
      <MetadataFields>
        <Metadata description="Looks at the object's last known position with the hand camera and re-segments it there." />
      </MetadataFields>
    </Action>
    <Action ID="PlaceInDrawer">
      <input_port name="drawer" type="DrawerEstimate" default="{search/drawer}">the drawer being opened</input_port>
      <input_port name="opening" type="float" default="{search/opening}">how far the drawer is pulled open (m), 0 if closed</input_port>
      <input_port name="choice" type="Choice" default="{fetch/choice}">the (body pose, grasp) pair being tried</input_port>
      <input_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid</input_port>
      <input_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</input_port>
      <MetadataFields>
        <Metadata description="Put the held object into the open drawer and check it lies there: a look into the drawer (hand camera depth) for where things stand on its bottom, the object over the freest spot (:func:`free_spot`), lowered compliantly until it touches or reaches the bottom (or as low between the walls as the arm reaches), fingers opened, hand out straight up, a second look, and stowed." />
      </MetadataFields>
    </Action>
    <Action ID="PlanBodyPose">
      <input_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid</input_port>
      <input_port name="grasps" type="Grasps" default="{fetch/grasps}">grasp candidates, best first</input_port>
      <input_port name="scan" type="Scan" default="{scan/scan}">the pre-scan (perception.scan.Scan)</input_port>
      <input_port name="blocked" type="list[BlockedSpot]" default="{run/blocked}">where walks met something; optional: read with a default, needs no writer</input_port>
      <output_port name="candidates" type="list[BodyCandidate]" default="{fetch/body_candidates}">body poses to grasp from, best first</output_port>
      <inout_port name="plan" type="FetchPlan" default="{fetch/plan}">ranked (body pose, grasp) pairs and the ones given up on; optional: read with a default, needs no writer</inout_port>
      <input_port name="weights" type="JointWeights">parameter</input_port>
      <input_port name="radii" type="tuple[float, ...]">parameter</input_port>
      <input_port name="per_ring" type="int">parameter</input_port>
      <MetadataFields>
        <Metadata description="Rings of body poses around the target (inside the scan, line of sight, footprint free, one the body can walk into), scored by obstacle and target distance, then ranked jointly with the grasps (paper eq." />
      </MetadataFields>
    </Action>
    <Action ID="PlanDrawerStand">
      <input_port name="drawer" type="DrawerEstimate" default="{search/drawer}">the drawer being opened</input_port>
      <input_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</input_port>
      <output_port name="stand" type="Pose" default="{search/drawer_stand}">a 4x4 body pose in the map frame</output_port>
      <output_port name="opening" type="float" default="{search/opening}">how far the drawer is pulled open (m), 0 if closed</output_port>
      <input_port name="stand_offs" type="tuple[float, ...]">parameter</input_port>
      <input_port name="pull" type="float">parameter</input_port>
      <input_port name="inspect" type="bool" default="False">parameter</input_port>
      <MetadataFields>
        <Metadata description="Writes the body pose in front of the drawer, facing it along its axis, from which the arm reaches the whole pull and that the walk reaches with the body's footprint free (:func:`drawer_stand`), and that this drawer is not open yet (an opening left from the drawer before is not this one's to close); fails when no such stand exists, before anything moves." />
      </MetadataFields>
    </Action>
    <Action ID="PlanPlacementStand">
      <input_port name="drawer" type="DrawerEstimate" default="{search/drawer}">the drawer being opened</input_port>
      <input_port name="opening" type="float" default="{search/opening}">how far the drawer is pulled open (m), 0 if closed</input_port>
      <input_port name="choice" type="Choice" default="{fetch/choice}">the (body pose, grasp) pair being tried</input_port>
      <input_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid</input_port>
      <input_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</input_port>
      <output_port name="stand" type="Pose" default="{fetch/body_goal}">a 4x4 body pose in the map frame</output_port>
      <MetadataFields>
        <Metadata description="Writes the body pose before the open drawer from which the arm reaches into it with the held object and, where one does, that keeps the walk's margin from the obstacles (:func:`placement_stand`): often nearer than the stand the pull needed." />
      </MetadataFields>
    </Action>
    <Action ID="PlanViewpoints">
      <input_port name="cabinet" type="QueryMatch" default="{search/cabinet}">the cabinet being looked at</input_port>
      <input_port name="scan" type="Scan" default="{scan/scan}">the pre-scan (perception.scan.Scan)</input_port>
      <input_port name="blocked" type="list[BlockedSpot]" default="{run/blocked}">where walks met something; optional: read with a default, needs no writer</input_port>
      <output_port name="views" type="list[Pose]" default="{search/views}">body poses to look at the cabinet from</output_port>
      <output_port name="sightings" type="list[DrawerEstimate]" default="{search/sightings}">drawer estimates</output_port>
      <input_port name="count" type="int">parameter</input_port>
      <input_port name="weights" type="JointWeights">parameter</input_port>
      <MetadataFields>
        <Metadata description="Valid body poses around the cabinet (rings at 1.75-2.25 m, VIEW_MARGIN clear of the rest where possible), picked by farthest-point sampling and visited nearest first from where the body stands (:func:`view_tour`)." />
      </MetadataFields>
    </Action>
    <Action ID="RefineAxis">
      <input_port name="drawers" type="list[DrawerEstimate]" default="{search/drawers}">drawer estimates</input_port>
      <inout_port name="drawer" type="DrawerEstimate" default="{search/drawer}">the drawer being opened</inout_port>
      <input_port name="kappa" type="float">parameter</input_port>
      <input_port name="max_shift" type="float" default="0.1">parameter</input_port>
      <MetadataFields>
        <Metadata description="Looks at the handle from close up (a burst of averaged captures, from a second hand height where the first view did not refine it), re-estimates handle and axis, and keeps a refinement only if its handle is within ``max_shift`` of the estimate (LONE_SHIFT when no other handle in the view is as near; else keeps the estimate)." />
      </MetadataFields>
    </Action>
    <Action ID="Release">
      <input_port name="obstacles" type="ObstacleMap" default="{scan/obstacles}">the obstacle map of the scan, with blocked spots added</input_port>
      <input_port name="choice" type="Choice" default="{fetch/choice}">the (body pose, grasp) pair being tried; optional: read with a default, needs no writer</input_port>
      <input_port name="target" type="QueryMatch" default="{fetch/target}">the object: its mask, points and centroid; optional: read with a default, needs no writer</input_port>
      <input_port name="drop_reach" type="float">parameter</input_port>
      <input_port name="height" type="float" default="0.25">parameter</input_port>
      <input_port name="clearance" type="float" default="0.3">parameter</input_port>
      <MetadataFields>
        <Metadata description="Put the object down near the front of the robot where the scan shows room for it (something at the start may stand within the arm's reach), open the gripper and stow the arm." />
      </MetadataFields>
    </Action>
    <Action ID="Relocalise">
      <input_port name="scan" type="Scan" default="{scan/scan}">the pre-scan (perception.scan.Scan)</input_port>
      <output_port name="report" type="Relocalisation" default="{run/relocalisation}">the latest re-localisation, applied or not</output_port>
      <input_port name="gates" type="Gates">parameter</input_port>
      <input_port name="looks" type="str" default="None">parameter</input_port>
      <input_port name="near" type="float" default="0.0">parameter</input_port>
      <MetadataFields>
        <Metadata description="Looks around with the hand camera, registers the depth onto the scan and corrects the robot's map frame when the gates allow; writes a :class:`Relocalisation` under ``report_key``." />
      </MetadataFields>
    </Action>
    <Action ID="RememberStart">
      <output_port name="start" type="Pose" default="{mission/start_pose}">a 4x4 body pose in the map frame</output_port>
      <MetadataFields>
        <Metadata description="Writes the current body pose as the mission's start pose." />
      </MetadataFields>
    </Action>
    <Action ID="ReportFinding">
      <input_port name="found" type="Finding" default="{search/found}">where the object was seen in a drawer</input_port>
      <MetadataFields>
        <Metadata description="Records where the object was found (text log and a 3D marker); its message is the result." />
      </MetadataFields>
    </Action>
    <Action ID="ReportNotFound">
      <input_port name="drawers" type="list[DrawerEstimate]" default="{search/drawers}">drawer estimates; optional: read with a default, needs no writer</input_port>
      <input_port name="inspected" type="int" default="{search/inspected}">a count; optional: read with a default, needs no writer</input_port>
      <input_port name="log" type="list[str]" default="{search/log}">notes for the result; optional: read with a default, needs no writer</input_port>
      <MetadataFields>
        <Metadata description="Always FAILURE, saying that no drawer held the object, how many drawers could be looked into and what happened at each cabinet." />
      </MetadataFields>
    </Action>
    <Decorator ID="RobotTimeout">
      <input_port name="duration" type="float">parameter</input_port>
      <MetadataFields>
        <Metadata description="FAILURE (and the child stopped) once the child has run ``duration`` seconds of robot time." />
      </MetadataFields>
    </Decorator>
    <Action ID="SafetyGuard">
      <input_port name="min_battery" type="float" default="0.1">parameter</input_port>
      <MetadataFields>
        <Metadata description="SUCCESS while the robot is safe; FAILURE (with the reason) on e-stop, lost lease, a robot fault or a battery below ``min_battery``." />
      </MetadataFields>
    </Action>
    <Action ID="Skip">
      <input_port name="note" type="str">parameter</input_port>
      <MetadataFields>
        <Metadata description="Always SUCCESS, saying what was skipped: the last child of a Selector whose other children may fail without failing the mission (a view that cannot be reached, say)." />
      </MetadataFields>
    </Action>
    <Action ID="StowArm">
      <MetadataFields>
        <Metadata description="Fold the arm (whatever the gripper holds stays held)." />
      </MetadataFields>
    </Action>
  </TreeNodesModel>
</root>
