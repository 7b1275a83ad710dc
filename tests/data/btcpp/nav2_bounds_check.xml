<!-- The shape of Nav2's navigate_to_pose_w_bounds_check.xml: a Sequence (with memory) around a
     ReactiveSequence, {key} ports and literal ports. -->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence name="NavigateWithBoundsCheck">
      <ComputePathToPose goal="{goal}" path="{path}" planner_id="GridBased"/>
      <ReactiveSequence name="TrackPath">
        <IsWithinPathTrackingBounds max_error="1.0"/>
        <FollowPath path="{path}" controller_id="FollowPath"/>
      </ReactiveSequence>
    </Sequence>
  </BehaviorTree>
</root>
