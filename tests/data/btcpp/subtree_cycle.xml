<root BTCPP_format="4" main_tree_to_execute="A">
  <BehaviorTree ID="A">
    <ReactiveFallback name="top">
      <Stop/>
      <SubTree ID="B"/>
    </ReactiveFallback>
  </BehaviorTree>
  <BehaviorTree ID="B">
    <ReactiveSequence name="inner">
      <Go/>
      <SubTree ID="A"/>
    </ReactiveSequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Condition ID="Stop"/>
    <Action ID="Go"/>
  </TreeNodesModel>
</root>
