<!-- The reactive part of the bounds-check navigator alone, with a TreeNodesModel: importable. -->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <ReactiveSequence name="TrackPath">
      <IsWithinPathTrackingBounds max_error="1.0"/>
      <FollowPath path="{path}" controller_id="FollowPath"/>
    </ReactiveSequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Condition ID="IsWithinPathTrackingBounds"><input_port name="max_error"/></Condition>
    <Action ID="FollowPath"><input_port name="path"/><input_port name="controller_id"/></Action>
  </TreeNodesModel>
</root>
