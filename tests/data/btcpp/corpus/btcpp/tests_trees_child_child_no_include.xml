<root BTCPP_format="4" main_tree_to_execute = "ChildNoInclude">
  <BehaviorTree ID="ChildNoInclude">
    <AlwaysSuccess />
  </BehaviorTree>
</root>
