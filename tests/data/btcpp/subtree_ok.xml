<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <ReactiveFallback name="top">
      <AtGoal/>
      <SubTree ID="Approach"/>
    </ReactiveFallback>
  </BehaviorTree>
  <BehaviorTree ID="Approach">
    <ReactiveSequence name="approach">
      <PathClear/>
      <Drive speed="0.5"/>
    </ReactiveSequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Condition ID="AtGoal"/>
    <Condition ID="PathClear"/>
    <Action ID="Drive"/>
  </TreeNodesModel>
</root>
