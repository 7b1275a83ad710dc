<root BTCPP_format="4">
  <BehaviorTree ID="M">
    <ReactiveSequence name="s">
      <Go/>
  </BehaviorTree>
</root>
