<root BTCPP_format="4" main_tree_to_execute = "ParentNoInclude">
  <BehaviorTree ID="ParentNoInclude">
    <AlwaysSuccess />
  </BehaviorTree>
</root>
