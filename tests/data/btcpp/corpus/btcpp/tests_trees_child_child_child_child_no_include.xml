<root BTCPP_format="4" main_tree_to_execute = "ChildChildNoInclude">
  <BehaviorTree ID="ChildChildNoInclude">
    <AlwaysSuccess />
  </BehaviorTree>
</root>
