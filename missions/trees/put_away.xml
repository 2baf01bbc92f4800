<?xml version="1.0" encoding="UTF-8"?>
<!-- The put-away mission: put the queried object into a drawer and push the drawer closed.
     Spot has one gripper, and the pull and the object both need it: the drawer is opened first, with
     the hand free, and left open while the object is fetched; the object is then put in and the drawer
     pushed closed with the empty hand. One grasp of the object, never putting it down to free the hand,
     and a drawer that will not open (or is too small for the object) is found out before the object has
     been moved at all. The {knobs} are the configuration's (`spot-compose config example`): the fetch's
     for the fetch, the search's for the drawers; with recovery off every retry runs once and the
     re-localisations are left out. -->
<root BTCPP_format="4" main_tree_to_execute="put-away">
  <include path="walk_with_timeout.xml"/>
  <include path="look_at_cabinets.xml"/>
  <include path="open_drawer.xml"/>
  <include path="try_pair.xml"/>
  <BehaviorTree ID="put-away">
    <ReactiveSequence name="put away">
      <SafetyGuard/>
      <Sequence name="put-away mission">
        <RememberStart/>
        <LoadScan/>
        <LocalizeObject threshold="{query.threshold}"/> <!-- a query matching nothing fails before anything moves -->
        <!-- 0.32, not the scan's 0.33: in rooms of this mission a dresser competes with the room's other
             furniture; on the validation rooms (seeds 5000-5013) cabinets scored 0.324-0.455, other masks
             at most 0.319. A mask taken for a cabinet wrongly only costs its views. -->
        <LocalizeCabinets threshold="0.32"/>
        <SubTree ID="LookAtCabinets" name="cabinets" cabinets="{search/cabinets}" cabinet="{search/cabinet}"
                 views="{search/views}" view="{search/view}" drawers="{search/drawers}"/>
        <ForEachUntilSuccess name="each drawer until one opens" source="{search/drawers}" item="{search/drawer}">
          <Fallback name="open a drawer">
            <Sequence name="open one that fits">
              <DrawerFitsObject opening="{drawers.pull_distance}"/>
              <SubTree ID="OpenDrawer" name="drawer" drawer="{search/drawer}" stand="{search/drawer_stand}"/>
            </Sequence>
            <Sequence name="tidy up">
              <CloseDrawer name="close drawer again"/>
              <AlwaysFailure name="next drawer" _bookkeeping="true"/> <!-- the loop goes on -->
            </Sequence>
          </Fallback>
        </ForEachUntilSuccess>
        <RetryUntilSuccessful name="fetch attempts" num_attempts="{fetch.attempts}">
          <Sequence name="attempt">
            <Fallback name="know where the object is">
              <BlackboardFlagIsFalse name="object where expected?" flag="{fetch/target_lost}"/>
              <ObserveTarget/>
            </Fallback>
            <EstimateGrasps/>
            <PlanBodyPose weights="{joint_optimisation.weights}" radii="{body_planning.grasp_radii}"
                          per_ring="{body_planning.grasp_per_ring}"/>
            <RetryUntilSuccessful name="try body poses and grasps" num_attempts="{fetch.pairs_per_attempt}">
              <SubTree ID="TryPair" name="pair" goal="{fetch/body_goal}"/>
            </RetryUntilSuccessful>
          </Sequence>
        </RetryUntilSuccessful>
        <Carry/>
        <!-- straight to where the object goes in, planned clear of the open drawer, and there, with recovery,
             re-localised and the few centimetres walked: the walk back turned the heading 2-2.7 degrees off (5 cm
             at the drawer; dev seeds 122, 126). The drawer was measured at the pull in a map corrected there. The
             held object fills the lower half of each look, 0.15-0.3 m from the camera, and the open drawer ahead
             is no part of the scan: the depth within 0.5 m of the camera is left out (with it, a 14 cm correction,
             all of it wrong, once put an object on what lay in the drawer) -->
        <PlanPlacementStand stand="{fetch/body_goal}"/>
        <SubTree ID="WalkWithTimeout" name="back" timeout="return to drawer timeout" walk="return to drawer"
                 goal="{fetch/body_goal}" duration="{fetch.walk_timeout_s}"/>
        <Relocalise name="re-localise at the drawer" gates="{relocalisation.gates}" near="0.5" _recovery="only"/>
        <Navigate name="correct the placement stand" goal="{fetch/body_goal}" shortcut="0.2" _recovery="only"/>
        <!-- the hand camera looks into the drawer before and after the release: the object goes where the look
             saw room, and the placement fails (honestly, the drawer left open) when the object is not seen
             lying on the bottom afterwards: the fingers opening says nothing of where it fell -->
        <PlaceInDrawer/>
        <Fallback name="close it">
          <CloseDrawer/>
          <Sequence name="close it from the pull's stand"> <!-- the push is the pull's way back -->
            <Navigate name="step back to the drawer stand" goal="{search/drawer_stand}" shortcut="0.5"/>
            <CloseDrawer name="close drawer from its stand"/>
          </Sequence>
        </Fallback>
        <StowArm/>
      </Sequence>
    </ReactiveSequence>
  </BehaviorTree>
</root>
