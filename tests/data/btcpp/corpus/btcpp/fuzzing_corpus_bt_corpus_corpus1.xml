<root BTCPP_format="4">
        <BehaviorTree ID="MainTree">
            <Sequence name="root">
                <AlwaysSuccess name="success"/>
            </Sequence>
        </BehaviorTree>
    </root>
